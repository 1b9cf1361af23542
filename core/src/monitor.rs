//! The timing of every command on the plant's own clock: sample step,
//! effect step, hold, input delay, period and age, checked against the
//! theorem's premise (zero delay, every hold below `tau*`) as they happen.
//!
//! Everything is counted in plant steps (ticks), so the plant measures its
//! controller exactly, with no clock shared between them: the controller
//! echoes the step of the state it sampled, the plant knows the step at
//! which each command took effect. Plain data, no allocation; the loops feed
//! it, the runtime turns its intervals into records and histograms.
//!
//! Definitions, for the command computed from the state at `s_k` that takes
//! effect at `e_k` and is replaced at `e_{k+1}` (the next applied command,
//! computed from `s_{k+1}`):
//!
//! | quantity | steps | meaning |
//! |---|---|---|
//! | delay `D_k` | `e_k - s_k` | input delay: `[s_k, e_k)` is still driven by `u_{k-1}` |
//! | hold | `e_{k+1} - e_k` | how long `u_k` was applied |
//! | period `T_k` | `s_{k+1} - s_k` | the sampling period the theory's `tau` means |
//! | age | `e_{k+1} - s_k` | `T_k + D_{k+1}`: how old `u_k`'s sample is when it is replaced |
//!
//! The theorem (Proposition `sppp`) assumes `D_k = 0` and `T_k < tau*`;
//! with zero delays hold = period. Its premise is checked per interval
//! ([`TheoremBreak`]); the verified region of the paper's premise is checked
//! by the runtime on the [`TimingBox`] of the run.

use crate::plant::Tick;

/// A command the plant put in force.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Applied {
    /// Sample index; `None` for the safe command in force from step 0 until
    /// the first command.
    pub k: Option<u64>,
    /// Step of the state the command was computed from (0 for the initial
    /// safe command).
    pub sample_step: Tick,
    /// First step the command drives.
    pub effect_step: Tick,
}

/// One command's interval: from its effect to the next command's effect (or
/// to the end of the run, when the run cut it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Interval {
    /// The command.
    pub cmd: Applied,
    /// The step the next command took effect (or the run ended).
    pub end_step: Tick,
    /// Sample step of the next applied command; `None` when the run cut the
    /// interval.
    pub next_sample_step: Option<Tick>,
}

impl Interval {
    /// Whether the run ended while the command was in force.
    pub fn cut(&self) -> bool {
        self.next_sample_step.is_none()
    }

    /// Steps the command was applied.
    pub fn hold(&self) -> u64 {
        self.end_step.saturating_sub(self.cmd.effect_step)
    }

    /// Input delay, steps (0 for the initial safe command).
    pub fn delay(&self) -> u64 {
        self.cmd.effect_step.saturating_sub(self.cmd.sample_step)
    }

    /// Age of the command's sample when it was replaced, steps.
    pub fn age(&self) -> u64 {
        self.end_step.saturating_sub(self.cmd.sample_step)
    }

    /// Sampling period `s_{k+1} - s_k`, steps. A cut interval's is not
    /// known: it is reported as its age `end - s_k` (in the timing box it
    /// counts only as far as the box's delays cannot explain that age, see
    /// [`TimingBox`]).
    pub fn period(&self) -> u64 {
        self.next_sample_step
            .unwrap_or(self.end_step)
            .saturating_sub(self.cmd.sample_step)
    }
}

/// Which part of the timing broke a premise.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Component {
    /// The period (with zero delay: the hold) was too long.
    Period,
    /// The command took effect after its sampling instant.
    Delay,
}

/// The first interval that broke the theorem's premise.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TheoremBreak {
    /// Sample index (`None`: the initial safe command held too long).
    pub k: Option<u64>,
    /// What broke.
    pub component: Component,
    /// Its value, plant steps (the hold for [`Component::Period`]).
    pub steps: u64,
    /// The step at which the break became known.
    pub at_step: Tick,
}

/// The smallest box `[period] x [delay]` (plant steps) holding the timing of
/// every command interval so far: what the verified region is asked about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TimingBox {
    /// Shortest period of a closed interval.
    pub period_min: u64,
    /// Longest period (cut intervals included, by their lower bound).
    pub period_max: u64,
    /// Shortest delay.
    pub delay_min: u64,
    /// Longest delay.
    pub delay_max: u64,
}

impl TimingBox {
    /// The box of one interval.
    pub fn first(i: &Interval) -> TimingBox {
        let d = i.delay();
        let mut b = TimingBox {
            // A cut interval says nothing about how short periods are.
            period_min: u64::MAX,
            period_max: 0,
            delay_min: d,
            delay_max: d,
        };
        b.add(i);
        b
    }

    /// Widen to hold `i`; returns whether the box grew.
    ///
    /// A cut interval (the run ended while its command was in force) has no
    /// next sample: all it shows is that the next command took effect no
    /// earlier than the end, `T_k + D_{k+1} >= end - s_k` (its age). A box
    /// whose periods and delays reach that sum already holds it: its
    /// period counts only by what the box's longest delay cannot explain,
    /// `age - D_max`. (With zero delay that is `end - s_k`, as before; a
    /// run of 100-step periods and 20-step delays cut 119 steps after a
    /// sample is not a period of 119.)
    pub fn add(&mut self, i: &Interval) -> bool {
        let before = *self;
        self.delay_min = self.delay_min.min(i.delay());
        self.delay_max = self.delay_max.max(i.delay());
        if i.cut() {
            let p = i.age().saturating_sub(self.delay_max);
            self.period_max = self.period_max.max(p);
        } else {
            let p = i.period();
            self.period_min = self.period_min.min(p);
            self.period_max = self.period_max.max(p);
        }
        *self != before
    }

    /// Whether every interval so far had zero delay.
    pub fn no_delay(&self) -> bool {
        self.delay_max == 0
    }
}

/// Hold intervals against the thresholds, and the delays.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct HoldCounts {
    /// Hold intervals checked: every closed one, the initial safe hold, and
    /// a cut or open one as soon as it passed `tau*`.
    pub holds: u64,
    /// Longer than `tau*` (open intervals count the moment they pass it).
    pub over_tau_star: u64,
    /// Longer than `1.1 tau`.
    pub over_1_1_tau: u64,
    /// Longer than `2 tau`.
    pub over_2_tau: u64,
    /// Of the `over_tau_star`, those counted while still open.
    pub open_over_tau_star: u64,
    /// Commands that took effect after their sampling instant (delay > 0).
    pub delayed: u64,
}

/// The constants the monitor checks against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Plant step `h`, seconds.
    pub h: f64,
    /// Nominal period `tau`, seconds.
    pub tau: f64,
    /// The theorem's bound, when `c1` is known.
    pub tau_star: Option<f64>,
}

impl Limits {
    /// Whether a hold of `steps` is longer than `limit` seconds (the
    /// comparison every count uses, so all of them agree to the step).
    #[inline]
    fn longer(&self, steps: u64, limit: f64) -> bool {
        steps as f64 * self.h > limit
    }

    /// The shortest hold, in steps, longer than `tau*`.
    fn first_over_tau_star(&self) -> Option<u64> {
        let ts = self.tau_star?;
        if !ts.is_finite() || !(self.h > 0.0) {
            return None;
        }
        let mut s = libm::floor(ts / self.h) as u64;
        while !self.longer(s, ts) {
            s += 1;
        }
        while s > 0 && self.longer(s - 1, ts) {
            s -= 1;
        }
        Some(s)
    }
}

/// What [`TimingMonitor::on_effect`] and [`TimingMonitor::on_end`] learnt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closed {
    /// The interval that ended.
    pub interval: Interval,
    /// Its hold is longer than `tau*` (a violation row).
    pub over_tau_star: bool,
    /// Its hold is longer than `1.1 tau`.
    pub over_1_1_tau: bool,
    /// Its hold is longer than `2 tau`.
    pub over_2_tau: bool,
    /// The timing box grew with it (its new extent).
    pub box_grew: Option<TimingBox>,
}

/// The plant-side timing monitor of one run.
#[derive(Debug, Clone)]
pub struct TimingMonitor {
    limits: Limits,
    current: Applied,
    /// The open interval was already counted above `tau*`.
    open_counted: bool,
    first_over: Option<u64>,
    counts: HoldCounts,
    timing_box: Option<TimingBox>,
    theorem: Option<TheoremBreak>,
    commands: u64,
}

impl TimingMonitor {
    /// A monitor at step 0, with the safe command in force.
    pub fn new(limits: Limits) -> Self {
        TimingMonitor {
            first_over: limits.first_over_tau_star(),
            limits,
            current: Applied {
                k: None,
                sample_step: 0,
                effect_step: 0,
            },
            open_counted: false,
            counts: HoldCounts::default(),
            timing_box: None,
            theorem: None,
            commands: 0,
        }
    }

    /// The constants.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// The command in force.
    pub fn current(&self) -> Applied {
        self.current
    }

    /// Commands applied so far.
    pub fn commands(&self) -> u64 {
        self.commands
    }

    /// The counts so far.
    pub fn counts(&self) -> HoldCounts {
        self.counts
    }

    /// The timing box of the command intervals so far (`None` before the
    /// first one closed).
    pub fn timing_box(&self) -> Option<TimingBox> {
        self.timing_box
    }

    /// The first break of the theorem's premise, if any so far.
    pub fn theorem_break(&self) -> Option<TheoremBreak> {
        self.theorem
    }

    /// Steps the command in force has been applied at step `n`.
    pub fn open_hold(&self, n: Tick) -> u64 {
        n.saturating_sub(self.current.effect_step)
    }

    /// Age at step `n` of the sample behind the command in force.
    pub fn open_age(&self, n: Tick) -> u64 {
        n.saturating_sub(self.current.sample_step)
    }

    /// The step at which the open interval's hold passes `tau*` (when it
    /// has not yet; the loop calls [`TimingMonitor::check_open`] then).
    pub fn open_deadline(&self) -> Option<Tick> {
        if self.open_counted {
            return None;
        }
        self.first_over.map(|s| self.current.effect_step + s)
    }

    /// The timing box with the interval in force as if the run were cut at
    /// `n` (its period so far: what the box's delays cannot explain of its
    /// age, as [`TimingBox::add`] counts a cut interval).
    pub fn open_box(&self, n: Tick) -> Option<TimingBox> {
        let cur = self.current;
        let b = self.timing_box();
        if cur.k.is_none() {
            return b;
        }
        let open = Interval {
            cmd: cur,
            end_step: n.max(cur.effect_step),
            next_sample_step: None,
        };
        Some(match b {
            None => TimingBox::first(&open),
            Some(mut b) => {
                b.add(&open);
                b
            }
        })
    }

    /// Count the open interval as soon as its hold passed `tau*` at step
    /// `n`. Returns true the one time it does. Cheap: one comparison
    /// almost always.
    #[inline]
    pub fn check_open(&mut self, n: Tick) -> bool {
        match self.open_deadline() {
            Some(d) if n >= d => {
                self.open_counted = true;
                self.counts.holds += 1;
                self.counts.over_tau_star += 1;
                self.counts.open_over_tau_star += 1;
                // Before any command, the theorem's u_0 (from x(0), due at
                // tick 0) is what is late: an input delay.
                let component = if self.current.k.is_none() {
                    Component::Delay
                } else {
                    Component::Period
                };
                self.note_theorem(self.current.k, component, self.open_hold(n), n);
                true
            }
            _ => false,
        }
    }

    fn note_theorem(&mut self, k: Option<u64>, component: Component, steps: u64, at_step: Tick) {
        if self.theorem.is_none() {
            self.theorem = Some(TheoremBreak {
                k,
                component,
                steps,
                at_step,
            });
        }
    }

    fn close(&mut self, interval: Interval) -> Closed {
        let hold = interval.hold();
        let l = self.limits;
        let over_ts = l.tau_star.is_some_and(|ts| l.longer(hold, ts));
        let over_1_1 = l.longer(hold, 1.1 * l.tau);
        let over_2 = l.longer(hold, 2.0 * l.tau);
        // A cut interval counts only when it already broke the premise: a
        // short last interval is the run's end, not the loop's timing.
        if !self.open_counted && (!interval.cut() || over_ts) {
            self.counts.holds += 1;
            self.counts.over_tau_star += over_ts as u64;
            if over_ts {
                self.note_theorem(interval.cmd.k, Component::Period, hold, interval.end_step);
            }
        }
        if !interval.cut() || over_1_1 {
            self.counts.over_1_1_tau += over_1_1 as u64;
            self.counts.over_2_tau += over_2 as u64;
        }
        let box_grew = if interval.cmd.k.is_none() {
            None
        } else {
            match &mut self.timing_box {
                None => {
                    let b = TimingBox::first(&interval);
                    self.timing_box = Some(b);
                    Some(b)
                }
                Some(b) => b.add(&interval).then_some(*b),
            }
        };
        Closed {
            interval,
            over_tau_star: over_ts,
            over_1_1_tau: over_1_1,
            over_2_tau: over_2,
            box_grew,
        }
    }

    /// Command `k`, computed from the state at `sample_step`, takes effect
    /// at `effect_step`; the interval of the command before it ends there.
    pub fn on_effect(&mut self, k: u64, sample_step: Tick, effect_step: Tick) -> Closed {
        // A delay is the cause of a long hold that ends with it: name it first.
        let delay = effect_step.saturating_sub(sample_step);
        if delay > 0 {
            self.counts.delayed += 1;
            // The hold in force was already noted past tau* while this
            // command was in flight (sampled before): its delay is the
            // cause, as `close` says of a long hold that ends with a late
            // command. Sampled after, the period was long.
            let cur = self.current;
            if let Some(t) = self.theorem.filter(|t| {
                self.open_counted
                    && t.k == cur.k
                    && t.at_step >= cur.effect_step
                    && (cur.k.is_none()
                        || (t.component == Component::Period && sample_step < t.at_step))
            }) {
                self.theorem = Some(TheoremBreak {
                    k: Some(k),
                    component: Component::Delay,
                    steps: delay,
                    at_step: t.at_step,
                });
            }
            self.note_theorem(Some(k), Component::Delay, delay, effect_step);
        }
        let ended = Interval {
            cmd: self.current,
            end_step: effect_step,
            next_sample_step: Some(sample_step),
        };
        let closed = self.close(ended);
        self.current = Applied {
            k: Some(k),
            sample_step,
            effect_step,
        };
        self.open_counted = false;
        self.commands += 1;
        closed
    }

    /// The run ended at `end_step`: the interval in force is cut there.
    pub fn on_end(&mut self, end_step: Tick) -> Closed {
        let cut = Interval {
            cmd: self.current,
            end_step,
            next_sample_step: None,
        };
        self.close(cut)
    }

    /// Whether the timing so far stayed inside the theorem's premise.
    pub fn inside_theorem(&self) -> bool {
        self.theorem.is_none() && self.limits.tau_star.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samg1() -> TimingMonitor {
        // h = 1 us, tau = 138 us, tau* = 138.41 us
        TimingMonitor::new(Limits {
            h: 1e-6,
            tau: 138e-6,
            tau_star: Some(0.01 / 72.25),
        })
    }

    #[test]
    fn a_hold_noted_open_past_tau_star_is_blamed_on_the_late_command_that_ends_it() {
        // Command 0, sampled at 0, takes effect at 208 (> tau* = 138.41):
        // the safe command's open hold passes tau* at 139, noted there.
        let mut m = samg1();
        assert_eq!(m.open_deadline(), Some(139));
        assert!(m.check_open(139));
        let t = m.theorem_break().unwrap();
        assert_eq!((t.k, t.component, t.at_step), (None, Component::Delay, 139));
        m.on_effect(0, 0, 208);
        let t = m.theorem_break().unwrap();
        assert_eq!(
            (t.k, t.component, t.steps, t.at_step),
            (Some(0), Component::Delay, 208, 139)
        );
        // Counted once, open.
        assert_eq!(m.counts().over_tau_star, 1);
        // The first command sampled late (a realtime start, a bridge) is
        // still the late u_0 of the theorem: its delay is named.
        let mut m = samg1();
        assert!(m.check_open(139));
        m.on_effect(0, 500, 3500);
        let t = m.theorem_break().unwrap();
        assert_eq!(
            (t.k, t.component, t.steps, t.at_step),
            (Some(0), Component::Delay, 3000, 139)
        );
        // A long period ended by an on-time command stays a period break.
        let mut m = samg1();
        m.on_effect(0, 0, 0);
        assert!(m.check_open(139));
        m.on_effect(1, 300, 301);
        let t = m.theorem_break().unwrap();
        assert_eq!((t.k, t.component), (Some(0), Component::Period));
    }

    #[test]
    fn zero_delay_lockstep_is_inside_the_theorem() {
        let mut m = samg1();
        let first = m.on_effect(0, 0, 0);
        assert_eq!(first.interval.hold(), 0, "the initial safe hold is empty");
        for k in 1..10u64 {
            let c = m.on_effect(k, 138 * k, 138 * k);
            let i = c.interval;
            assert_eq!(
                (i.hold(), i.delay(), i.period(), i.age()),
                (138, 0, 138, 138)
            );
            assert!(!c.over_tau_star);
        }
        let end = m.on_end(1380);
        assert!(end.interval.cut());
        assert_eq!(end.interval.hold(), 138);
        assert!(m.inside_theorem());
        let b = m.timing_box().unwrap();
        assert_eq!((b.period_min, b.period_max, b.delay_max), (138, 138, 0));
        // the initial (empty) safe hold and the nine closed ones; the cut last one is short
        assert_eq!(m.counts().holds, 1 + 9);
        assert_eq!(m.counts().delayed, 0);
    }

    #[test]
    fn a_delay_breaks_the_theorem_and_is_measured() {
        // samg1 with every command 14 steps late (0.1 tau*)
        let mut m = samg1();
        m.on_effect(0, 0, 14);
        let c = m.on_effect(1, 138, 152);
        let i = c.interval;
        assert_eq!(
            (i.delay(), i.hold(), i.period(), i.age()),
            (14, 138, 138, 152)
        );
        assert!(!c.over_tau_star, "the hold is below tau*");
        let b = m.theorem_break().unwrap();
        assert_eq!((b.k, b.component, b.steps), (Some(0), Component::Delay, 14));
        assert_eq!(m.counts().delayed, 2);
        assert!(!m.inside_theorem());
    }

    #[test]
    fn period_and_delay_are_separate_in_the_box() {
        let mut m = samg1();
        m.on_effect(0, 0, 40);
        m.on_effect(1, 90, 130);
        m.on_effect(2, 180, 190);
        let c = m.on_effect(3, 300, 310);
        let b = c.box_grew.unwrap();
        assert_eq!(
            (b.period_min, b.period_max, b.delay_min, b.delay_max),
            (90, 120, 10, 40)
        );
    }

    #[test]
    fn an_open_interval_counts_as_soon_as_it_passes_tau_star() {
        let mut m = samg1();
        m.on_effect(0, 0, 0);
        // 138 steps is below tau*, 139 is above (138.41 us)
        assert_eq!(m.open_deadline(), Some(139));
        assert!(!m.check_open(138));
        assert!(m.check_open(139));
        assert!(!m.check_open(140), "once");
        assert_eq!(m.counts().over_tau_star, 1);
        assert_eq!(m.counts().open_over_tau_star, 1);
        // it closes much later: not counted twice
        let c = m.on_effect(1, 138, 993_238);
        assert!(c.over_tau_star);
        assert_eq!(m.counts().over_tau_star, 1);
        // u_1 was sampled at 138, before the hold passed tau*: its delay
        // is the cause, from step 139.
        let b = m.theorem_break().unwrap();
        assert_eq!(
            (b.k, b.component, b.at_step),
            (Some(1), Component::Delay, 139)
        );
    }

    #[test]
    fn a_run_with_every_command_dropped_still_counts_its_hold() {
        // the safe command stays in force the whole second
        let mut m = samg1();
        assert!(m.check_open(500));
        let c = m.on_end(1_000_000);
        assert_eq!(c.interval.hold(), 1_000_000);
        assert_eq!(m.counts().holds, 1);
        assert_eq!(m.counts().over_tau_star, 1);
        assert_eq!(m.theorem_break().unwrap().k, None);
    }

    #[test]
    fn a_cut_interval_counts_only_when_it_broke_the_premise() {
        let mut m = samg1();
        m.on_effect(0, 0, 0);
        m.on_effect(1, 138, 138);
        // the run ends 20 steps into u_1: a short last hold, not a timing fault
        m.on_end(158);
        assert_eq!(m.counts().holds, 2);
        let b = m.timing_box().unwrap();
        assert_eq!(b.period_min, 138, "a cut interval does not shorten periods");
        // a stretched last hold never closes but is counted at the end
        let mut m = samg1();
        m.on_effect(0, 0, 0);
        let c = m.on_end(993_238);
        assert!(c.over_tau_star && c.over_2_tau);
        assert_eq!(m.counts().over_tau_star, 1);
        assert_eq!(m.timing_box().unwrap().period_max, 993_238);
    }

    #[test]
    fn a_run_cut_after_a_delayed_sample_does_not_stretch_the_period() {
        // samg1-rt: every command 100 steps apart, 20 steps late; the run
        // ends at 999 919, 119 steps after the last applied command's
        // sample (the next one, sampled at 999 900, was due at 999 920).
        let mut m = samg1();
        for k in 0..10_000u64 {
            m.on_effect(k, 100 * k, 100 * k + 20);
        }
        m.on_end(999_919);
        let b = m.timing_box().unwrap();
        assert_eq!(
            (b.period_min, b.period_max, b.delay_min, b.delay_max),
            (100, 100, 20, 20),
            "age 119 = period 99 + a delay of 20: inside the box"
        );
        // A cut far past what the delays explain still widens the period.
        let mut m = samg1();
        m.on_effect(0, 0, 20);
        m.on_effect(1, 100, 120);
        m.on_end(400);
        assert_eq!(m.timing_box().unwrap().period_max, 300 - 20);
        // The open box asked at an excursion counts the same way.
        let mut m = samg1();
        m.on_effect(0, 0, 20);
        m.on_effect(1, 100, 120);
        assert_eq!(m.open_box(219).unwrap().period_max, 100);
        assert_eq!(m.open_box(250).unwrap().period_max, 130);
    }

    #[test]
    fn the_tau_star_threshold_is_the_exact_step() {
        let l = Limits {
            h: 1e-6,
            tau: 1e-4,
            tau_star: Some(1e-4),
        };
        // 100 steps of 1e-6 is 1e-4 in floating point? the count decides.
        let s = l.first_over_tau_star().unwrap();
        assert!(l.longer(s, 1e-4) && !l.longer(s - 1, 1e-4));
        let none = Limits {
            tau_star: None,
            ..l
        };
        let mut m = TimingMonitor::new(none);
        assert_eq!(m.open_deadline(), None);
        assert!(!m.check_open(u64::MAX));
        assert!(!m.inside_theorem(), "no tau*, no theorem");
    }
}
