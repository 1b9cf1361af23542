//! The jitter and invariance monitor of a realtime run. Plant side: the
//! hold interval of every command (the open-loop interval the theory's tau
//! means) against `tau*`, `1.1 tau` and `2 tau`, sample-to-actuation and
//! transport latency, and the classification of every excursion. Controller
//! side: period, wake-up latency, staleness and compute time. Plain data and
//! histograms; the processes feed it and record its rows.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::engine::{SampleRecord, TrajectoryPoint};
use crate::histo::{NsHistogram, Percentiles};
use crate::invariance::Level;
use crate::recorder::CsvRow;

/// A command as the plant applied it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Effect {
    /// Sample index.
    pub k: u64,
    /// The command.
    pub u: f64,
    /// The state the controller sampled.
    pub x_sampled: f64,
    /// Plant step of that state.
    pub state_step: u64,
    /// First plant step the command was applied to.
    pub effect_step: u64,
    /// CLOCK_MONOTONIC when the plant picked the command up, ns.
    pub effect_ns: u64,
    /// CLOCK_MONOTONIC when the controller published it, ns.
    pub publish_ns: u64,
}

/// Counts of hold intervals against the thresholds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct HoldCounts {
    /// Completed hold intervals checked.
    pub holds: u64,
    /// Longer than `tau*`: the invariance guarantee's premise broken.
    pub over_tau_star: u64,
    /// Longer than `1.1 tau`.
    pub over_1_1_tau: u64,
    /// Longer than `2 tau`.
    pub over_2_tau: u64,
}

/// How an excursion is classified.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Classification {
    /// A hold interval above `tau*` preceded it (the open one or one of the
    /// two before it): the theory's timing premise did not hold.
    AssumptionBroken,
    /// The timing held (every recent hold below `tau*`) and the state still
    /// left: the plant does not obey the model's bounds (or `tau*` does not
    /// apply to it).
    ModelError,
}

impl Classification {
    /// The name used in CSV files.
    pub fn name(self) -> &'static str {
        match self {
            Classification::AssumptionBroken => "assumption_broken",
            Classification::ModelError => "model_error",
        }
    }
}

/// Plant-side timing monitor.
#[derive(Debug, Clone)]
pub struct HoldMonitor {
    h: f64,
    tau: f64,
    tau_star: Option<f64>,
    last: Option<Effect>,
    recent: [u64; 2],
    /// Hold intervals in simulated time (steps x h), ns.
    pub hold_ns: NsHistogram,
    /// Hold intervals in wall time (between the pick-ups), ns.
    pub hold_wall_ns: NsHistogram,
    /// Sample-to-actuation: from the sampled state's step to the effect step, ns.
    pub actuation_ns: NsHistogram,
    /// Transport: controller publish to plant pick-up, ns.
    pub transport_ns: NsHistogram,
    /// Counts against the thresholds.
    pub counts: HoldCounts,
    /// Commands that arrived but were replaced before any step applied them.
    pub superseded: u64,
    /// Set by the first [`HoldMonitor::on_effect`] when the initial hold
    /// of the safe command exceeded `tau*`.
    pub initial_violation: Option<ViolationRow>,
}

/// One `timing.csv` row: the plant's view of one command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimingRow {
    /// Sample index.
    pub k: u64,
    /// `applied`, `superseded` or `final` (hold cut by the end of the run).
    pub status: &'static str,
    /// Step of the sampled state.
    pub state_step: u64,
    /// First step the command was applied to (`superseded`: the step it was seen at).
    pub effect_step: u64,
    /// Hold interval, steps.
    pub hold_steps: u64,
    /// Hold interval, simulated ns.
    pub hold_ns: u64,
    /// Hold interval, wall ns.
    pub hold_wall_ns: u64,
    /// Sample-to-actuation, steps.
    pub actuation_steps: u64,
    /// Transport latency, ns.
    pub transport_ns: u64,
}

impl CsvRow for TimingRow {
    const HEADER: &'static str = "k,status,state_step,effect_step,hold_steps,hold_ns,hold_wall_ns,actuation_steps,transport_ns";
    fn write_row(&self, out: &mut String) {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{}",
            self.k,
            self.status,
            self.state_step,
            self.effect_step,
            self.hold_steps,
            self.hold_ns,
            self.hold_wall_ns,
            self.actuation_steps,
            self.transport_ns
        );
    }
}

/// One `violations.csv` row: a hold interval above `tau*`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViolationRow {
    /// Sample index of the command held too long; `None` for the safe
    /// command held from the start until the first command arrived.
    pub k: Option<u64>,
    /// Simulated time at the end of the hold, s.
    pub t: f64,
    /// The hold, steps.
    pub hold_steps: u64,
    /// The hold, simulated ns.
    pub hold_ns: u64,
    /// The state at the end of the hold.
    pub x: f64,
    /// Also above `1.1 tau`.
    pub over_1_1_tau: bool,
    /// Also above `2 tau`.
    pub over_2_tau: bool,
}

impl CsvRow for ViolationRow {
    const HEADER: &'static str = "k,t,hold_steps,hold_ns,x,over_1_1_tau,over_2_tau";
    fn write_row(&self, out: &mut String) {
        let k = self.k.map_or(String::new(), |k| k.to_string());
        let _ = writeln!(
            out,
            "{k},{},{},{},{},{},{}",
            self.t, self.hold_steps, self.hold_ns, self.x, self.over_1_1_tau, self.over_2_tau
        );
    }
}

/// One `excursions.csv` row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExcursionRow {
    /// Plant step at which the state left.
    pub step: u64,
    /// Its simulated time, s.
    pub t: f64,
    /// Which set it left.
    pub level: Level,
    /// The state.
    pub x: f64,
    /// The verdict on its cause.
    pub classification: Classification,
    /// Steps the command in effect had been held when it happened.
    pub open_hold_steps: u64,
    /// The longer of the two holds before it, steps.
    pub recent_hold_steps: u64,
}

impl CsvRow for ExcursionRow {
    const HEADER: &'static str = "step,t,level,x,classification,open_hold_steps,recent_hold_steps";
    fn write_row(&self, out: &mut String) {
        let level = match self.level {
            Level::Barrier => "barrier",
            Level::Div34 => "div34",
            Level::FinalSet => "final_set",
        };
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{}",
            self.step,
            self.t,
            level,
            self.x,
            self.classification.name(),
            self.open_hold_steps,
            self.recent_hold_steps
        );
    }
}

/// A `samples.csv` row with its division.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleRow(pub SampleRecord, pub Option<u8>);

impl CsvRow for SampleRow {
    const HEADER: &'static str = crate::record::SAMPLES_HEADER;
    fn write_row(&self, out: &mut String) {
        crate::record::sample_row(out, &self.0, self.1);
    }
}

/// A `trajectory.csv` row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryRow(pub TrajectoryPoint);

impl CsvRow for TrajectoryRow {
    const HEADER: &'static str = crate::record::TRAJECTORY_HEADER;
    fn write_row(&self, out: &mut String) {
        crate::record::trajectory_row(out, &self.0);
    }
}

/// What [`HoldMonitor::on_effect`] learnt about the previous command, now
/// that its hold ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoldEnded {
    /// The previous command as a sample (its `steps` = its hold).
    pub sample: SampleRecord,
    /// Its timing row.
    pub timing: TimingRow,
    /// Its violation, when the hold exceeded `tau*`.
    pub violation: Option<ViolationRow>,
}

impl HoldMonitor {
    /// A monitor for plant step `h`, period `tau` and bound `tau*`.
    pub fn new(h: f64, tau: f64, tau_star: Option<f64>) -> Self {
        HoldMonitor {
            h,
            tau,
            tau_star,
            last: None,
            recent: [0; 2],
            hold_ns: NsHistogram::new(),
            hold_wall_ns: NsHistogram::new(),
            actuation_ns: NsHistogram::new(),
            transport_ns: NsHistogram::new(),
            counts: HoldCounts::default(),
            superseded: 0,
            initial_violation: None,
        }
    }

    fn ns(&self, steps: u64) -> u64 {
        (steps as f64 * self.h * 1e9).round() as u64
    }

    /// A command that arrived together with a newer one and was never
    /// applied.
    pub fn on_superseded(&mut self, e: &Effect) -> TimingRow {
        self.superseded += 1;
        TimingRow {
            k: e.k,
            status: "superseded",
            state_step: e.state_step,
            effect_step: e.effect_step,
            hold_steps: 0,
            hold_ns: 0,
            hold_wall_ns: 0,
            actuation_steps: 0,
            transport_ns: e.effect_ns.saturating_sub(e.publish_ns),
        }
    }

    fn close(
        &mut self,
        prev: Effect,
        end_step: u64,
        end_ns: u64,
        x_now: f64,
        status: &'static str,
    ) -> HoldEnded {
        let hold_steps = end_step.saturating_sub(prev.effect_step);
        let hold_ns = self.ns(hold_steps);
        let hold_wall = end_ns.saturating_sub(prev.effect_ns);
        let mut violation = None;
        if status == "applied" {
            self.hold_ns.record(hold_ns);
            self.hold_wall_ns.record(hold_wall);
            self.counts.holds += 1;
            let held = hold_steps as f64 * self.h;
            let over_1_1 = held > 1.1 * self.tau;
            let over_2 = held > 2.0 * self.tau;
            self.counts.over_1_1_tau += over_1_1 as u64;
            self.counts.over_2_tau += over_2 as u64;
            if let Some(ts) = self.tau_star {
                if held > ts {
                    self.counts.over_tau_star += 1;
                    violation = Some(ViolationRow {
                        k: Some(prev.k),
                        t: end_step as f64 * self.h,
                        hold_steps,
                        hold_ns,
                        x: x_now,
                        over_1_1_tau: over_1_1,
                        over_2_tau: over_2,
                    });
                }
            }
            self.recent = [self.recent[1], hold_steps];
        }
        let actuation_steps = prev.effect_step.saturating_sub(prev.state_step);
        HoldEnded {
            sample: SampleRecord {
                k: prev.k,
                t: prev.state_step as f64 * self.h,
                x: prev.x_sampled,
                u: prev.u,
                steps: hold_steps,
            },
            timing: TimingRow {
                k: prev.k,
                status,
                state_step: prev.state_step,
                effect_step: prev.effect_step,
                hold_steps,
                hold_ns,
                hold_wall_ns: hold_wall,
                actuation_steps,
                transport_ns: prev.effect_ns.saturating_sub(prev.publish_ns),
            },
            violation,
        }
    }

    /// The watchdog put the safe command in force at step `n` (a
    /// `watchdog` row for `timing.csv`; the hold of the last command goes
    /// on until the next command, since all of it is open-loop time).
    pub fn on_safe(&mut self, n: u64, now_ns: u64) -> TimingRow {
        TimingRow {
            k: self.last.map_or(0, |e| e.k),
            status: "watchdog",
            state_step: n,
            effect_step: n,
            hold_steps: 0,
            hold_ns: 0,
            hold_wall_ns: now_ns.saturating_sub(self.last.map_or(now_ns, |e| e.effect_ns)),
            actuation_steps: 0,
            transport_ns: 0,
        }
    }

    /// The first command ends the initial hold of the safe command (from
    /// step 0): it is open-loop time too, so it is checked like any hold.
    fn close_initial(&mut self, e: &Effect, x_now: f64) -> Option<ViolationRow> {
        let hold_steps = e.effect_step;
        let held = hold_steps as f64 * self.h;
        self.hold_ns.record(self.ns(hold_steps));
        self.counts.holds += 1;
        let over_1_1 = held > 1.1 * self.tau;
        let over_2 = held > 2.0 * self.tau;
        self.counts.over_1_1_tau += over_1_1 as u64;
        self.counts.over_2_tau += over_2 as u64;
        self.recent = [self.recent[1], hold_steps];
        let ts = self.tau_star?;
        (held > ts).then(|| {
            self.counts.over_tau_star += 1;
            ViolationRow {
                k: None,
                t: e.effect_step as f64 * self.h,
                hold_steps,
                hold_ns: self.ns(hold_steps),
                x: x_now,
                over_1_1_tau: over_1_1,
                over_2_tau: over_2,
            }
        })
    }

    /// Command `e` takes effect now; the previous command's hold ends.
    /// `x_now` is the state at this step. For the first command, the
    /// initial hold's violation (if any) is returned in `initial`.
    pub fn on_effect(&mut self, e: Effect, x_now: f64) -> Option<HoldEnded> {
        self.initial_violation = None;
        if self.last.is_none() {
            self.initial_violation = self.close_initial(&e, x_now);
        }
        self.actuation_ns
            .record(self.ns(e.effect_step.saturating_sub(e.state_step)));
        self.transport_ns
            .record(e.effect_ns.saturating_sub(e.publish_ns));
        let ended = self
            .last
            .map(|prev| self.close(prev, e.effect_step, e.effect_ns, x_now, "applied"));
        self.last = Some(e);
        ended
    }

    /// The run ended at `end_step`: the last command's hold is cut there
    /// (recorded as `final`, not checked against the thresholds).
    pub fn on_end(&mut self, end_step: u64, end_ns: u64, x_now: f64) -> Option<HoldEnded> {
        self.last
            .take()
            .map(|prev| self.close(prev, end_step, end_ns, x_now, "final"))
    }

    /// Steps the command in effect has been held at step `n` (from the
    /// start when none arrived yet).
    pub fn open_hold_steps(&self, n: u64) -> u64 {
        n.saturating_sub(self.last.map_or(0, |e| e.effect_step))
    }

    /// Classify an excursion that starts at step `n`.
    pub fn classify(&self, n: u64) -> (Classification, u64, u64) {
        let open = self.open_hold_steps(n);
        let recent = self.recent[0].max(self.recent[1]);
        let broken = match self.tau_star {
            Some(ts) => {
                let limit = ts / self.h;
                open as f64 > limit || recent as f64 > limit
            }
            // Without tau* there is no timing premise to break.
            None => false,
        };
        let c = if broken {
            Classification::AssumptionBroken
        } else {
            Classification::ModelError
        };
        (c, open, recent)
    }

    /// The monitor's tables.
    pub fn tables(&self) -> HoldTables {
        HoldTables {
            hold_ns: self.hold_ns.percentiles(),
            hold_wall_ns: self.hold_wall_ns.percentiles(),
            actuation_ns: self.actuation_ns.percentiles(),
            transport_ns: self.transport_ns.percentiles(),
            counts: self.counts,
            superseded: self.superseded,
        }
    }
}

/// The plant side's percentile tables and counts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HoldTables {
    /// Hold intervals, simulated ns.
    pub hold_ns: Percentiles,
    /// Hold intervals, wall ns.
    pub hold_wall_ns: Percentiles,
    /// Sample-to-actuation latency, ns.
    pub actuation_ns: Percentiles,
    /// Transport latency, ns.
    pub transport_ns: Percentiles,
    /// Counts against the thresholds.
    pub counts: HoldCounts,
    /// Commands replaced before they were applied.
    pub superseded: u64,
}

/// One `controller.csv` row of a realtime run: one sample index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRow {
    /// Sample index.
    pub k: u64,
    /// `sent`, or `missed` (skipped after an overrun).
    pub status: &'static str,
    /// Absolute deadline `t0 + k tau`, CLOCK_MONOTONIC ns.
    pub deadline_ns: u64,
    /// Actual wake-up, ns (0 when missed).
    pub wake_ns: u64,
    /// Wake-up to previous wake-up, ns (0 for the first).
    pub period_ns: u64,
    /// Wake-up minus deadline, ns.
    pub wake_latency_ns: u64,
    /// Age of the sampled state at wake-up, ns.
    pub staleness_ns: u64,
    /// Wake-up to publication of `u_k`, ns.
    pub compute_ns: u64,
    /// Plant step of the sampled state.
    pub state_step: u64,
    /// Sampled state.
    pub x: f64,
    /// Command.
    pub u: f64,
}

impl CsvRow for TickRow {
    const HEADER: &'static str =
        "k,status,deadline_ns,wake_ns,period_ns,wake_latency_ns,staleness_ns,compute_ns,state_step,x_k,u_k";
    fn write_row(&self, out: &mut String) {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{}",
            self.k,
            self.status,
            self.deadline_ns,
            self.wake_ns,
            self.period_ns,
            self.wake_latency_ns,
            self.staleness_ns,
            self.compute_ns,
            self.state_step,
            self.x,
            self.u
        );
    }
}

/// Controller-side timing monitor.
#[derive(Debug, Clone, Default)]
pub struct TickMonitor {
    /// Wake-up to wake-up, ns.
    pub period_ns: NsHistogram,
    /// `|period - tau|`, ns (the period error; 0 when not yet known).
    pub period_error_ns: NsHistogram,
    /// Nominal period `tau`, ns.
    pub tau_ns: u64,
    /// Wake-up minus deadline, ns.
    pub wake_latency_ns: NsHistogram,
    /// Age of the sampled state, ns.
    pub staleness_ns: NsHistogram,
    /// Wake-up to publication, ns.
    pub compute_ns: NsHistogram,
    /// Samples sent.
    pub sent: u64,
    /// Wake-ups after the next deadline had passed.
    pub overruns: u64,
    /// Sample indices skipped by the skip policy.
    pub missed: u64,
    /// Ticks that found no state newer than the previous tick's.
    pub no_new_state: u64,
    last_wake: Option<u64>,
}

/// The controller side's tables and counts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TickTables {
    /// Period, ns.
    pub period_ns: Percentiles,
    /// Period error `|period - tau|`, ns.
    pub period_error_ns: Percentiles,
    /// Wake-up latency, ns.
    pub wake_latency_ns: Percentiles,
    /// Staleness, ns.
    pub staleness_ns: Percentiles,
    /// Compute, ns.
    pub compute_ns: Percentiles,
    /// Samples sent.
    pub sent: u64,
    /// Overruns.
    pub overruns: u64,
    /// Skipped sample indices.
    pub missed: u64,
    /// Ticks without a new state.
    pub no_new_state: u64,
}

impl TickMonitor {
    /// A monitor for nominal period `tau_ns`.
    pub fn new(tau_ns: u64) -> Self {
        TickMonitor {
            tau_ns,
            ..Default::default()
        }
    }

    /// Record a tick that sent `u_k`; returns its row.
    #[allow(clippy::too_many_arguments)]
    pub fn on_sent(
        &mut self,
        k: u64,
        deadline_ns: u64,
        wake_ns: u64,
        publish_ns: u64,
        state_time_ns: u64,
        state_step: u64,
        x: f64,
        u: f64,
    ) -> TickRow {
        let period = self.last_wake.map_or(0, |w| wake_ns.saturating_sub(w));
        if self.last_wake.is_some() {
            self.period_ns.record(period);
            self.period_error_ns.record(period.abs_diff(self.tau_ns));
        }
        self.last_wake = Some(wake_ns);
        let latency = wake_ns.saturating_sub(deadline_ns);
        let stale = wake_ns.saturating_sub(state_time_ns);
        let compute = publish_ns.saturating_sub(wake_ns);
        self.wake_latency_ns.record(latency);
        self.staleness_ns.record(stale);
        self.compute_ns.record(compute);
        self.sent += 1;
        TickRow {
            k,
            status: "sent",
            deadline_ns,
            wake_ns,
            period_ns: period,
            wake_latency_ns: latency,
            staleness_ns: stale,
            compute_ns: compute,
            state_step,
            x,
            u,
        }
    }

    /// Record a skipped sample index.
    pub fn on_missed(&mut self, k: u64, deadline_ns: u64) -> TickRow {
        self.missed += 1;
        TickRow {
            k,
            status: "missed",
            deadline_ns,
            wake_ns: 0,
            period_ns: 0,
            wake_latency_ns: 0,
            staleness_ns: 0,
            compute_ns: 0,
            state_step: 0,
            x: f64::NAN,
            u: f64::NAN,
        }
    }

    /// The tables.
    pub fn tables(&self) -> TickTables {
        TickTables {
            period_ns: self.period_ns.percentiles(),
            period_error_ns: self.period_error_ns.percentiles(),
            wake_latency_ns: self.wake_latency_ns.percentiles(),
            staleness_ns: self.staleness_ns.percentiles(),
            compute_ns: self.compute_ns.percentiles(),
            sent: self.sent,
            overruns: self.overruns,
            missed: self.missed,
            no_new_state: self.no_new_state,
        }
    }
}

/// The one-line verdict of a realtime run: what the state did against the
/// guarantee's sets, what the timing did against `tau*`, and what to do.
pub fn realtime_verdict(
    s: &crate::engine::Summary,
    holds: &HoldTables,
    assumption_broken: u64,
    model_error: u64,
) -> String {
    let c = holds.counts;
    let us = |ns: u64| ns as f64 / 1e3;
    let timing = match s.tau_star {
        Some(ts) => format!(
            "{} of {} holds above tau* = {:.1} us (max hold {:.1} us, p99 {:.1} us)",
            c.over_tau_star,
            c.holds,
            ts * 1e6,
            us(holds.hold_ns.max),
            us(holds.hold_ns.p99)
        ),
        None => format!("no tau* (no c1); max hold {:.1} us", us(holds.hold_ns.max)),
    };
    let left = if let Some(b) = s.left_barrier {
        Some(format!("the state LEFT THE BARRIER at t = {:.6} s", b.t))
    } else if s.left_div34_after_entry {
        Some("the state left Div 3 u Div 4 after entering it".to_string())
    } else if s.left_final_set_after_entry {
        Some("the state left the final set Div 4 after entering it".to_string())
    } else {
        None
    };
    match left {
        None if c.over_tau_star == 0 => format!(
            "HELD: the state never left a set it had entered, at any plant step; {timing}"
        ),
        None => format!(
            "HELD, BUT THE PREMISE BROKE: {timing}; the guarantee was void for those intervals: cut the jitter (rt knobs, cores) or tau"
        ),
        Some(what) if assumption_broken > 0 && model_error == 0 => format!(
            "VIOLATED (assumption broken): {what}; {timing}; every excursion followed a hold above tau*: fix the timing (tau, rt setup), not the controller"
        ),
        Some(what) if model_error > 0 && assumption_broken == 0 => format!(
            "VIOLATED (model error): {what} with every recent hold below tau*; {timing}: the plant breaks the scenario's bounds (dbar, g1, g2)"
        ),
        Some(what) => format!(
            "VIOLATED: {what}; {assumption_broken} excursion(s) after holds above tau* (assumption broken), {model_error} with the timing held (model error); {timing}"
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn effect(k: u64, state_step: u64, effect_step: u64) -> Effect {
        Effect {
            k,
            u: k as f64,
            x_sampled: 0.001 * k as f64,
            state_step,
            effect_step,
            effect_ns: effect_step * 1000,
            publish_ns: effect_step * 1000 - 700,
        }
    }

    #[test]
    fn holds_are_measured_between_effects_and_checked() {
        // samg1-like: h = 1 us, tau = 138 us, tau* = 138.4 us
        let mut m = HoldMonitor::new(1e-6, 138e-6, Some(1.3841e-4));
        assert!(m.on_effect(effect(0, 0, 2), 0.0).is_none());
        let e = m.on_effect(effect(1, 138, 140), 0.001).unwrap();
        assert_eq!(e.timing.hold_steps, 138);
        assert_eq!(e.timing.actuation_steps, 2);
        assert!(e.violation.is_none());
        assert_eq!(e.sample.k, 0);
        assert_eq!(e.sample.steps, 138);
        // a 1 ms stall: hold of u_1 is 1002 steps, over tau*, 1.1 tau and 2 tau
        let e = m.on_effect(effect(2, 1140, 1142), 0.009).unwrap();
        let v = e.violation.unwrap();
        assert_eq!((v.k, v.hold_steps, v.x), (Some(1), 1002, 0.009));
        assert!(v.over_1_1_tau && v.over_2_tau);
        // the initial 2-step hold of the safe command counts as a hold
        assert_eq!(m.counts.holds, 3);
        assert_eq!(m.counts.over_tau_star, 1);
        assert_eq!(m.counts.over_2_tau, 1);
        // 139 steps: above tau* (138.41) and not above 1.1 tau
        let e = m.on_effect(effect(3, 1279, 1281), 0.0).unwrap();
        assert!(e.violation.is_some() && !e.violation.unwrap().over_1_1_tau);
        assert_eq!(m.hold_ns.len(), 4);
        assert_eq!(m.actuation_ns.len(), 4);
        assert_eq!(m.transport_ns.percentiles().max, 700);
    }

    #[test]
    fn excursions_are_classified_by_the_holds_before_them() {
        let mut m = HoldMonitor::new(1e-6, 138e-6, Some(1.3841e-4));
        m.on_effect(effect(0, 0, 2), 0.0);
        m.on_effect(effect(1, 138, 140), 0.0);
        m.on_effect(effect(2, 276, 278), 0.0);
        assert_eq!(m.classify(300).0, Classification::ModelError);
        // the open hold grows past tau*
        assert_eq!(m.classify(278 + 139).0, Classification::AssumptionBroken);
        // a long hold two intervals back still counts
        m.on_effect(effect(3, 1000, 1002), 0.0);
        m.on_effect(effect(4, 1138, 1140), 0.0);
        assert_eq!(m.classify(1150).0, Classification::AssumptionBroken);
        m.on_effect(effect(5, 1276, 1278), 0.0);
        m.on_effect(effect(6, 1414, 1416), 0.0);
        assert_eq!(m.classify(1420).0, Classification::ModelError);
    }

    #[test]
    fn the_final_hold_is_recorded_but_not_checked() {
        let mut m = HoldMonitor::new(1e-6, 138e-6, Some(1.3841e-4));
        m.on_effect(effect(0, 0, 2), 0.0);
        let e = m.on_end(5000, 5_000_000, 0.0).unwrap();
        assert_eq!(e.timing.status, "final");
        assert!(e.violation.is_none());
        assert_eq!(m.counts.holds, 1, "only the initial hold");
    }

    #[test]
    fn a_late_first_command_breaks_the_premise() {
        let mut m = HoldMonitor::new(1e-6, 138e-6, Some(1.3841e-4));
        // the controller's first command arrives 150 ms after step 0
        assert!(m.on_effect(effect(0, 143_000, 150_000), 0.7).is_none());
        let v = m.initial_violation.expect("initial hold above tau*");
        assert_eq!((v.k, v.hold_steps), (None, 150_000));
        assert_eq!(m.counts.over_tau_star, 1);
    }
}
