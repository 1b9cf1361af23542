//! The monitor's histograms: on the plant side, the timing of every command
//! (hold, delay, period, age, transport; counted by the core's
//! [`tauguard_core::monitor::TimingMonitor`]); on the controller side,
//! period, wake-up latency, staleness and compute time.

use serde::{Deserialize, Serialize};

use crate::histo::{NsHistogram, Percentiles};
use crate::rows::TickRow;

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

/// The timing histograms of the commands, in simulated ns of the plant.
#[derive(Debug, Clone, Default)]
pub struct TimingHistograms {
    /// Holds.
    pub hold_ns: NsHistogram,
    /// Holds in wall time (realtime).
    pub hold_wall_ns: NsHistogram,
    /// Input delays (sample to actuation).
    pub delay_ns: NsHistogram,
    /// Periods (sample to next sample).
    pub period_ns: NsHistogram,
    /// Ages (sample to replacement).
    pub age_ns: NsHistogram,
    /// Transport (realtime).
    pub transport_ns: NsHistogram,
}

/// The percentile tables of [`TimingHistograms`], with the counts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TimingTables {
    /// Holds.
    pub hold_ns: Percentiles,
    /// Holds in wall time.
    pub hold_wall_ns: Percentiles,
    /// Input delays; `actuation_ns` in records schema 1.
    #[serde(alias = "actuation_ns")]
    pub delay_ns: Percentiles,
    /// Periods.
    pub period_ns: Percentiles,
    /// Ages.
    pub age_ns: Percentiles,
    /// Transport.
    pub transport_ns: Percentiles,
    /// Holds against the thresholds, delays.
    pub counts: tauguard_core::monitor::HoldCounts,
    /// Commands replaced before they were applied.
    pub superseded: u64,
}

impl TimingHistograms {
    /// Record the interval `c` closed.
    pub fn record(&mut self, c: &tauguard_core::monitor::Closed, h: f64, hold_wall_ns: u64) {
        let ns = |steps: u64| crate::rows::steps_ns(steps, h);
        let i = &c.interval;
        // The safe command's initial hold is counted, not a command's timing.
        if i.cmd.k.is_some() {
            self.hold_ns.record(ns(i.hold()));
            if hold_wall_ns > 0 {
                self.hold_wall_ns.record(hold_wall_ns);
            }
            self.delay_ns.record(ns(i.delay()));
            self.age_ns.record(ns(i.age()));
            if !i.cut() {
                self.period_ns.record(ns(i.period()));
            }
        }
    }

    /// The tables.
    pub fn tables(
        &self,
        counts: tauguard_core::monitor::HoldCounts,
        superseded: u64,
    ) -> TimingTables {
        TimingTables {
            hold_ns: self.hold_ns.percentiles(),
            hold_wall_ns: self.hold_wall_ns.percentiles(),
            delay_ns: self.delay_ns.percentiles(),
            period_ns: self.period_ns.percentiles(),
            age_ns: self.age_ns.percentiles(),
            transport_ns: self.transport_ns.percentiles(),
            counts,
            superseded,
        }
    }

    /// Named histograms, for the `.hlog`.
    pub fn named(&self) -> [(&'static str, &NsHistogram); 6] {
        [
            ("hold_ns", &self.hold_ns),
            ("hold_wall_ns", &self.hold_wall_ns),
            ("delay_ns", &self.delay_ns),
            ("period_ns", &self.period_ns),
            ("age_ns", &self.age_ns),
            ("transport_ns", &self.transport_ns),
        ]
    }
}
