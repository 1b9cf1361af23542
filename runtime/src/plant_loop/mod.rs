//! The one plant loop: the per-step body (apply the commands that are due,
//! advance the device, watch every step, record) written once, driven by a
//! schedule that decides only when states are sampled or published and when
//! commands are awaited or taken ([`sampled`] for the in-process engine,
//! two-process lockstep and replay; [`realtime`] for the free-running plant).
//!
//! Whatever the device (the simulated plant or a hardware driver) and
//! whatever the schedule, the same code injects the faults, measures the
//! timing of every command, classifies every excursion and judges the run.

pub mod lockstep;
pub mod realtime;
pub mod sampled;

use std::collections::VecDeque;

use crate::exit::{self, Failure};
use crate::faults::FaultPlan;
use crate::invariance::{InvarianceWatch, Level};
use crate::judge::{Seen, EXCURSIONS_KEPT};
use crate::monitor::{TimingHistograms, TimingTables};
use crate::plant::{Device, PlantError, PlantErrorKind, Tick};
use crate::records::Records;
use crate::report::{Counters, ExcursionCounts, RunMode, SampleStats, Summary, Verdict, Watchdog};
use crate::rows::{ExcursionRow, FaultRow, SampleRecord, SampleRow, TimingRow, ViolationRow};
use crate::Scenario;
use tauguard_core::monitor::{Closed, Limits, TimingBox, TimingMonitor};
use tauguard_core::observe::{StepObserver, TrajectoryPoint};
use tauguard_core::state::StateVec;

/// A command waiting for its effect step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pending {
    /// Sample index.
    pub k: u64,
    /// Step of the state it was computed from.
    pub sample_step: Tick,
    /// The step it is due to take effect.
    pub effect_step: Tick,
    /// The command (already checked finite, or replaced by the safe one).
    pub u: f64,
    /// The sampled state.
    pub x_sampled: f64,
    /// CLOCK_MONOTONIC of its pick-up by the plant, ns (realtime; else 0).
    pub pick_ns: u64,
    /// Controller publish to plant pick-up, ns (realtime; else 0).
    pub transport_ns: u64,
}

/// A device failure, as an exit code and a message, with its kind.
pub fn device_failure<E: PlantError>(e: E) -> Failure {
    let kind = match e.kind() {
        PlantErrorKind::Timeout => "timeout",
        PlantErrorKind::OutOfRange => "out of range",
        PlantErrorKind::Disconnected => "disconnected",
        _ => "other",
    };
    Failure::new(exit::DEVICE, format!("plant device ({kind}): {e}"))
}

/// The state of one plant loop.
pub struct PlantLoop<'s, D: Device, R: Records> {
    /// The scenario.
    pub scn: &'s Scenario,
    /// The device.
    pub dev: D,
    /// The records.
    pub rec: R,
    obs: StepObserver,
    mon: TimingMonitor,
    stats: SampleStats,
    queue: VecDeque<Pending>,
    /// The current tick and the state there.
    n: Tick,
    x: f64,
    /// The full state there.
    state: StateVec,
    /// The tick the state `x` belongs to (a lagging sensor's is earlier).
    x_tick: Tick,
    /// The value applied now (the safe command under the watchdog).
    u: f64,
    /// The command in force: its sample index, value and sampled state.
    u_k: Option<u64>,
    cur_u: f64,
    cur_x_sampled: f64,
    /// Realtime bookkeeping of the command in force.
    effect_ns: u64,
    transport_ns: u64,
    /// Counts.
    pub counters: Counters,
    /// The watchdog.
    pub watchdog: Watchdog,
    safe: bool,
    safe_in_interval: bool,
    run_tag: u64,
    hist: TimingHistograms,
    seen: Vec<Seen>,
    /// (k, box) each time the timing box grew.
    box_history: Vec<(u64, TimingBox)>,
    plan: FaultPlan,
    divisions: Option<crate::theory::Divisions>,
}

/// What a finished loop reports.
pub struct LoopResult<R> {
    /// The records sink.
    pub rec: R,
    /// The loop summary.
    pub summary: Summary,
    /// The verdict.
    pub verdict: Verdict,
    /// The timing tables.
    pub timing: TimingTables,
    /// The histograms.
    pub hist: TimingHistograms,
    /// The classified excursions.
    pub excursions: Vec<ExcursionRow>,
    /// Excursion counts by classification.
    pub excursion_counts: ExcursionCounts,
    /// Counts of the commands.
    pub counters: Counters,
    /// The watchdog.
    pub watchdog: Watchdog,
    /// The last tick and state.
    pub end_step: Tick,
}

impl<R> LoopResult<R> {
    /// The run's report of this finished loop.
    pub fn report(
        &self,
        end: &crate::outcome::End,
        plant: Option<crate::report::PlantSide>,
    ) -> crate::report::RunReport {
        let r = self;
        let ending = end.ending();
        let mut report = crate::report::RunReport {
            schema: crate::rows::RECORDS_SCHEMA,
            summary: r.summary.clone(),
            verdict: r.verdict.clone(),
            verdict_line: String::new(),
            complete: ending.ended == crate::outcome::Ended::Completed,
            interrupted: ending.ended == crate::outcome::Ended::Interrupted,
            ending,
            timing: r.timing,
            commands: r.counters,
            excursion_classes: r.excursion_counts,
            watchdog: r.watchdog,
            run_id: None,
            processes: None,
            plant,
            controller: None,
            recorded: None,
            provenance: None,
            observer: None,
        };
        report.compose_line();
        report
    }

    /// The records sink, and the result without it.
    pub fn split(self) -> (R, LoopResult<()>) {
        let LoopResult {
            rec,
            summary,
            verdict,
            timing,
            hist,
            excursions,
            excursion_counts,
            counters,
            watchdog,
            end_step,
        } = self;
        (
            rec,
            LoopResult {
                rec: (),
                summary,
                verdict,
                timing,
                hist,
                excursions,
                excursion_counts,
                counters,
                watchdog,
                end_step,
            },
        )
    }
}

impl<'s, D: Device, R: Records> PlantLoop<'s, D, R> {
    /// A loop at step 0 over `dev`, the safe command in force.
    pub fn new(scn: &'s Scenario, mut dev: D, rec: R) -> Result<Self, Failure> {
        let m0 = dev.read(0).map_err(device_failure)?;
        let x0 = m0.x;
        dev.hold_safe(scn.safe_command, 0).map_err(device_failure)?;
        let mut obs = StepObserver::new(
            InvarianceWatch::new(scn.eps, scn.divisions()),
            scn.plant.h,
            scn.total_steps,
            scn.trajectory_points,
        );
        obs.set_command(scn.safe_command);
        // The initial state arms the sets it is inside, as sample 0 does.
        obs.watch.on_sample(0, 0.0, x0);
        let mut rec = rec;
        rec.trajectory(TrajectoryPoint::initial(x0));
        Ok(PlantLoop {
            scn,
            dev,
            rec,
            obs,
            mon: TimingMonitor::new(Limits {
                h: scn.plant.h,
                tau: scn.tau,
                tau_star: scn.tau_star(),
            }),
            stats: SampleStats::new(scn),
            queue: VecDeque::new(),
            n: 0,
            x: x0,
            state: m0.state,
            x_tick: 0,
            u: scn.safe_command,
            u_k: None,
            cur_u: scn.safe_command,
            cur_x_sampled: x0,
            effect_ns: 0,
            transport_ns: 0,
            counters: Counters::default(),
            watchdog: Watchdog {
                periods: scn.watchdog_periods,
                safe_command: scn.safe_command,
                ..Default::default()
            },
            safe: false,
            safe_in_interval: false,
            run_tag: 0,
            hist: TimingHistograms::default(),
            seen: Vec::new(),
            box_history: Vec::new(),
            plan: scn.fault_plan(),
            divisions: scn.divisions(),
        })
    }

    /// The run's tag, carried by the monitor's feed.
    pub fn set_run_tag(&mut self, tag: u64) {
        self.run_tag = tag;
    }

    /// The current tick.
    #[inline]
    pub fn n(&self) -> Tick {
        self.n
    }

    /// The state at the current tick.
    #[inline]
    pub fn x(&self) -> f64 {
        self.x
    }

    /// The full state at the current tick.
    #[inline]
    pub fn state(&self) -> &StateVec {
        &self.state
    }

    /// The step the command in force took effect (`None`: the safe command
    /// since step 0).
    pub fn effect_step(&self) -> Option<Tick> {
        self.u_k.map(|_| self.mon.current().effect_step)
    }

    /// The extremes of the sliding variable and the sets left since the last
    /// call, for the state about to be published.
    pub fn since_published(&mut self) -> tauguard_core::observe::SincePublished {
        self.obs.take_since_published(self.x)
    }

    /// The tick the current state belongs to (earlier than [`Self::n`] for a
    /// lagging sensor).
    #[inline]
    pub fn x_tick(&self) -> Tick {
        self.x_tick
    }

    /// The command in force and its sample index.
    pub fn command(&self) -> (f64, Option<u64>) {
        (self.u, self.u_k)
    }

    /// Whether the watchdog's safe command is in force.
    pub fn safe(&self) -> bool {
        self.safe
    }

    /// The fault plan.
    pub fn plan(&self) -> &FaultPlan {
        &self.plan
    }

    /// The timing monitor.
    pub fn monitor(&self) -> &TimingMonitor {
        &self.mon
    }

    /// Commands waiting for their effect step.
    pub fn pending(&self) -> usize {
        self.queue.len()
    }

    /// Record the faults of sample `k` taken at `step`, when any.
    pub fn note_faults(&mut self, k: u64, step: Tick, f: crate::faults::SampleFaults) {
        if !f.is_none() {
            self.counters.faults_injected += 1;
            self.rec.fault(FaultRow { k, step, faults: f });
        }
    }

    /// A sample `x_k` taken at the current tick arms the sets it is inside.
    pub fn on_sample(&mut self, k: u64, sample_step: Tick, x_k: f64) {
        self.obs
            .watch
            .on_sample(k, sample_step as f64 * self.scn.plant.h, x_k);
    }

    /// Queue a command for its effect step. Commands take effect in the
    /// order of their sample index; one due before its predecessor's effect
    /// is applied at the same step (its predecessor is then superseded).
    pub fn queue(&mut self, mut p: Pending) {
        if !p.u.is_finite() {
            self.counters.non_finite_commands += 1;
            p.u = self.scn.safe_command;
        }
        if let Some(last) = self.queue.back() {
            p.effect_step = p.effect_step.max(last.effect_step);
        }
        p.effect_step = p.effect_step.max(self.n);
        self.queue.push_back(p);
    }

    /// The step the next queued command is due.
    pub fn next_due(&self) -> Option<Tick> {
        self.queue.front().map(|p| p.effect_step)
    }

    /// Record the interval of the command in force, which `c` closed.
    fn close(&mut self, c: Closed, hold_wall_ns: u64) {
        let h = self.scn.plant.h;
        let i = c.interval;
        if let Some(k) = i.cmd.k {
            let r = SampleRecord {
                k,
                t: i.cmd.sample_step as f64 * h,
                x: self.cur_x_sampled,
                u: self.cur_u,
                steps: i.hold(),
            };
            self.stats.add(&r);
            self.rec.sample(SampleRow(
                r,
                self.divisions.map(|d| d.classify(r.x).number()),
            ));
            self.rec
                .timing(TimingRow::of(&i, h, hold_wall_ns, self.transport_ns));
        }
        let since = self.obs.take_interval();
        let mut flags = 0;
        if i.cut() {
            flags |= crate::transport::msg::FEED_CUT;
        }
        if std::mem::take(&mut self.safe_in_interval) {
            flags |= crate::transport::msg::FEED_SAFE;
        }
        self.rec.interval(crate::transport::msg::IntervalReport {
            layout_version: crate::transport::LAYOUT_VERSION,
            flags,
            k: i.cmd.k.unwrap_or(crate::transport::msg::NO_COMMAND),
            sample_step: i.cmd.sample_step,
            effect_step: i.cmd.effect_step,
            end_step: i.end_step,
            sigma_sampled: self.cur_x_sampled,
            sigma_min: since.min,
            sigma_max: since.max,
            first_exit: since.first_exit,
            exit_sigma: since.exit_x,
            exits: since.exits,
            non_finite: since.non_finite,
            u: self.cur_u,
            run_tag: self.run_tag,
            sigma_end: self.x,
        });
        self.hist.record(&c, h, hold_wall_ns);
        if c.over_tau_star {
            self.rec.violation(ViolationRow::of(&c, h, self.x));
        }
        if let (Some(b), Some(k)) = (c.box_grew, i.cmd.k) {
            self.box_history.push((k, b));
        }
    }

    /// Apply one command now: the device takes it, the interval of the one
    /// before closes.
    fn apply(&mut self, p: Pending, now_ns: u64) -> Result<(), Failure> {
        let effect = self
            .dev
            .write(p.u, p.x_sampled, self.n)
            .map_err(device_failure)?;
        if effect > self.n {
            // The actuator has its own latency: the old command drives the
            // steps until then.
            self.run_to(effect)?;
        }
        let c = self.mon.on_effect(p.k, p.sample_step, self.n);
        let wall = if self.effect_ns == 0 || now_ns == 0 {
            0
        } else {
            now_ns.saturating_sub(self.effect_ns)
        };
        self.close(c, wall);
        if self.u_k.is_some_and(|last| p.k != last + 1) {
            self.counters.k_gaps += 1;
        }
        self.u = p.u;
        self.u_k = Some(p.k);
        self.cur_u = p.u;
        self.cur_x_sampled = p.x_sampled;
        self.effect_ns = p.pick_ns;
        self.transport_ns = p.transport_ns;
        if p.pick_ns > 0 {
            self.hist.transport_ns.record(p.transport_ns);
        }
        self.obs.set_command(p.u);
        if self.safe {
            self.safe = false;
            self.watchdog.resumed += 1;
        }
        Ok(())
    }

    /// Apply every queued command due at the current tick; one due at the
    /// same tick as a newer one is superseded (never drives a step).
    pub fn apply_due(&mut self, now_ns: u64) -> Result<(), Failure> {
        while let Some(p) = self.queue.front().copied() {
            if p.effect_step > self.n {
                break;
            }
            self.queue.pop_front();
            if self.queue.front().is_some_and(|q| q.effect_step <= self.n) {
                self.counters.superseded += 1;
                self.rec.timing(TimingRow {
                    k: p.k,
                    status: crate::rows::Status::Superseded,
                    state_step: p.sample_step,
                    effect_step: self.n,
                    hold_steps: 0,
                    hold_ns: 0,
                    hold_wall_ns: 0,
                    actuation_steps: 0,
                    transport_ns: p.transport_ns,
                    period_steps: 0,
                    age_steps: 0,
                });
                continue;
            }
            self.apply(p, now_ns)?;
        }
        Ok(())
    }

    /// The watchdog: put the safe command in force now (realtime).
    pub fn engage_safe(&mut self, now_ns: u64) -> Result<(), Failure> {
        self.dev
            .hold_safe(self.scn.safe_command, self.n)
            .map_err(device_failure)?;
        self.safe = true;
        self.safe_in_interval = true;
        self.u = self.scn.safe_command;
        self.obs.set_command(self.u);
        self.watchdog.engaged += 1;
        self.watchdog.first_engaged_step.get_or_insert(self.n);
        self.rec.timing(TimingRow {
            k: self.u_k.unwrap_or(0),
            status: crate::rows::Status::Watchdog,
            state_step: self.n,
            effect_step: self.n,
            hold_steps: 0,
            hold_ns: 0,
            hold_wall_ns: now_ns.saturating_sub(self.effect_ns),
            actuation_steps: 0,
            transport_ns: 0,
            period_steps: 0,
            age_steps: 0,
        });
        Ok(())
    }

    /// Advance to tick `to` with the command in force (no command is due
    /// before it), watching every step.
    fn run_to(&mut self, to: Tick) -> Result<(), Failure> {
        while self.n < to {
            let (reached, m) = self
                .dev
                .advance(self.n, to, &mut self.obs)
                .map_err(device_failure)?;
            if self.safe {
                self.watchdog.steps_in_safe_state += reached - self.n;
            }
            self.n = reached;
            self.x = m.x;
            self.state = m.state;
            self.x_tick = m.tick;
            self.events();
        }
        Ok(())
    }

    /// Handle what the observer flagged: a trajectory point, a set left.
    #[inline]
    fn events(&mut self) {
        if let Some(p) = self.obs.take_point() {
            self.rec.trajectory(p);
        }
        if let Some((left, step)) = self.obs.take_left() {
            self.mon.check_open(step);
            for (i, level) in Level::ALL.iter().enumerate() {
                if left & (1 << i) == 0 {
                    continue;
                }
                if self.seen.len() < EXCURSIONS_KEPT {
                    self.seen
                        .push(Seen::at(&self.mon, self.scn.plant.h, step, *level, self.x));
                }
            }
        }
    }

    /// Advance to `end` (the next tick the schedule needs), applying the
    /// queued commands at their effect steps on the way.
    pub fn run_until(&mut self, end: Tick, now_ns: u64) -> Result<(), Failure> {
        loop {
            self.apply_due(now_ns)?;
            self.mon.check_open(self.n);
            if self.n >= end {
                return Ok(());
            }
            // Stop where the hold in force passes tau*, so the break is
            // noted at its own step whatever the schedule (the observer of
            // the wire notes it there too).
            let to = self.next_due().map_or(end, |d| d.min(end));
            let to = self.mon.open_deadline().map_or(to, |d| d.min(to));
            self.run_to(to)?;
        }
    }

    /// End the run at the current tick: cut the interval in force, classify
    /// the excursions, judge.
    pub fn finish(
        mut self,
        mode: RunMode,
        wall_seconds: f64,
        premise: &crate::premise::Premise,
    ) -> LoopResult<R> {
        let n = self.n;
        let x = self.x;
        if let Some(p) = self.obs.flush(n, x) {
            self.rec.trajectory(p);
        }
        self.mon.check_open(n);
        let c = self.mon.on_end(n);
        let wall = if self.effect_ns == 0 {
            0
        } else {
            crate::timing::mono_ns().saturating_sub(self.effect_ns)
        };
        self.close(c, wall);
        self.rec.idle();

        let summary = self.stats.summarize(
            self.scn,
            mode,
            &self.obs.watch,
            self.mon.counts(),
            x,
            n,
            wall_seconds,
        );
        let plant = if self.dev.keeps_declared_bounds() {
            crate::report::PlantBounds::Kept
        } else {
            crate::report::PlantBounds::Unseen
        };
        let j = crate::judge::judge(
            self.scn,
            premise,
            &self.mon,
            &self.box_history,
            &self.seen,
            &summary,
            crate::judge::Evidence {
                plant,
                commands: self.counters,
            },
        );
        let timing = self
            .hist
            .tables(self.mon.counts(), self.counters.superseded);
        LoopResult {
            rec: self.rec,
            summary,
            verdict: j.verdict,
            timing,
            hist: self.hist,
            excursions: j.excursions,
            excursion_counts: j.counts,
            counters: self.counters,
            watchdog: self.watchdog,
            end_step: n,
        }
    }
}
