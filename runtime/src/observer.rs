//! tauguard's observer: the monitor of a run computed from the wire alone
//! (the plant side's feed of closed intervals, and the commands), so that a
//! plant or controller written in any language is judged by tauguard, never
//! by itself. It runs in the launcher.
//!
//! It calls the same timing monitor in the same order as the plant loop
//! (every command's effect, the step a hold passes tau*, the first step of
//! each set left in an interval, the end), so its samples, timing and
//! violations rows, holds and verdict are the plant loop's exactly. It sees
//! the first excursion of each set per interval, with the count of the
//! others: `excursions.csv` holds those first ones.

use crate::invariance::{InvarianceWatch, Level};
use crate::judge::{Seen, EXCURSIONS_KEPT};
use crate::monitor::TimingHistograms;
use crate::plant_loop::LoopResult;
use crate::premise::Premise;
use crate::records::{MemoryRecords, Records};
pub use crate::report::FeedCounts;
use crate::report::{Counters, RunMode, SampleStats, Watchdog};
use crate::rows::{SampleRecord, SampleRow, TimingRow, ViolationRow};
use crate::transport::feed::ObserverPorts;
use crate::transport::msg::{self, IntervalReport, NO_COMMAND};
use crate::Scenario;

use tauguard_core::monitor::{Closed, Limits, TimingBox, TimingMonitor};

/// The observer of one run.
pub struct Observer<'s> {
    scn: &'s Scenario,
    tag: u64,
    mon: TimingMonitor,
    watch: InvarianceWatch,
    stats: SampleStats,
    rec: MemoryRecords,
    /// Whether it keeps the run's rows (for a plant side that records
    /// nothing) or only judges.
    rows: bool,
    /// Where the kept rows go as the run goes, instead of `rec`.
    stream: Option<(std::path::PathBuf, crate::records::FileRecords)>,
    hist: TimingHistograms,
    seen: Vec<Seen>,
    box_history: Vec<(u64, TimingBox)>,
    /// The report of the interval in force in the monitor.
    current: Option<IntervalReport>,
    feed: FeedCounts,
    ended: bool,
    divisions: Option<crate::theory::Divisions>,
}

impl<'s> Observer<'s> {
    /// An observer of `scn`'s run `run_id`.
    pub fn new(scn: &'s Scenario, run_id: &str) -> Self {
        Observer {
            scn,
            tag: msg::run_tag(run_id),
            mon: TimingMonitor::new(Limits {
                h: scn.plant.h,
                tau: scn.tau,
                tau_star: scn.tau_star(),
            }),
            watch: InvarianceWatch::new(scn.eps, scn.divisions()),
            stats: SampleStats::new(scn),
            // Not sized by the run: a day of samg1 would be 30 GB reserved
            // at the start (the launcher streams or drops its rows anyway).
            rec: MemoryRecords::default(),
            rows: true,
            stream: None,
            hist: TimingHistograms::default(),
            seen: Vec::new(),
            box_history: Vec::new(),
            current: None,
            feed: FeedCounts::default(),
            ended: false,
            divisions: scn.divisions(),
        }
    }

    /// The same observer keeping no rows: it still judges the run (the
    /// monitor, the watch, the statistics, the histograms, the verdict) but
    /// its records stay empty. For a plant side that writes its own rows
    /// (tauguard's plant process), whose rows `launch::gather` keeps.
    pub fn without_rows(mut self) -> Self {
        self.rows = false;
        self.rec = MemoryRecords::default();
        self
    }

    /// Write its rows into the folder `dir` as the run goes (writer
    /// threads on `core`, every row kept), so that its memory stays flat
    /// however long the run; on an error it keeps them in memory.
    /// [`Observer::take_stream`] gives the writers back to be finished.
    pub fn stream_rows(
        &mut self,
        dir: &std::path::Path,
        core: Option<usize>,
    ) -> std::io::Result<()> {
        crate::files::create_dir(dir)?;
        let files = crate::records::FileRecords::create(
            dir,
            core,
            crate::records::writer::Overflow::Block,
            false,
        )?;
        self.stream = Some((dir.to_path_buf(), files));
        Ok(())
    }

    /// The folder and the writers of [`Observer::stream_rows`].
    pub fn take_stream(&mut self) -> Option<(std::path::PathBuf, crate::records::FileRecords)> {
        self.stream.take()
    }

    /// Where the rows go: nowhere, the writers, or memory.
    fn sink(&mut self) -> Option<&mut dyn Records> {
        if !self.rows {
            return None;
        }
        Some(match &mut self.stream {
            Some((_, f)) => f,
            None => &mut self.rec,
        })
    }

    /// Whether the plant side said the run ended (its last report came).
    pub fn ended(&self) -> bool {
        self.ended
    }

    /// Whether any report of this run came.
    pub fn saw_run(&self) -> bool {
        self.feed.reports > 0
    }

    /// What it counted of the wire.
    pub fn feed(&self) -> FeedCounts {
        self.feed
    }

    /// Take whatever is waiting on the ports; returns how many messages
    /// were.
    pub fn poll(&mut self, ports: &ObserverPorts) -> usize {
        let mut any = 0;
        while let Ok(Some(c)) = ports.try_command() {
            any += 1;
            if c.flags & msg::CMD_FINAL != 0 {
                // The controller's goodbye, not a command.
            } else if c.run_tag != self.tag {
                self.feed.foreign_commands += 1;
            } else {
                self.feed.commands += 1;
                self.feed.non_finite_commands += u64::from(!c.u.is_finite());
            }
        }
        loop {
            match ports.try_report() {
                Ok(Some(r)) => {
                    any += 1;
                    self.report(&r);
                }
                // A report of another layout: counted as foreign, never read.
                Err(crate::transport::ChannelError::LayoutVersion { .. }) => {
                    any += 1;
                    self.feed.foreign += 1;
                }
                _ => break,
            }
        }
        any
    }

    /// One closed interval, in the order the plant side published them.
    pub fn report(&mut self, r: &IntervalReport) {
        if r.run_tag != self.tag {
            self.feed.foreign += 1;
            return;
        }
        if self.ended {
            self.feed.after_end += 1;
            return;
        }
        let h = self.scn.plant.h;
        let expected_start = self.current.map_or(0, |c| c.end_step);
        if r.effect_step != expected_start {
            self.feed.gaps += 1;
        }
        self.feed.reports += 1;
        if r.flags & msg::FEED_SAFE != 0 {
            self.feed.watchdog_intervals += 1;
        }
        if r.k == NO_COMMAND {
            // The safe command from tick 0: the initial state arms the sets,
            // as sample 0 does in the plant loop.
            self.watch.on_sample(0, 0.0, r.sigma_sampled);
        } else {
            let c = self.mon.on_effect(r.k, r.sample_step, r.effect_step);
            self.closed(c);
            self.watch
                .on_sample(r.k, r.sample_step as f64 * h, r.sigma_sampled);
        }
        self.current = Some(*r);
        self.events(r);
        let max_abs = if r.sigma_min <= r.sigma_max {
            r.sigma_min.abs().max(r.sigma_max.abs())
        } else {
            0.0
        };
        self.watch
            .take_account(max_abs, r.exits, r.first_exit, r.non_finite);
        // The trajectory: one envelope point per interval.
        if let Some(rec) = self.sink() {
            rec.trajectory(tauguard_core::observe::TrajectoryPoint {
                t: r.end_step as f64 * h,
                x: r.sigma_end,
                x_min: r.sigma_min.min(r.sigma_end),
                x_max: r.sigma_max.max(r.sigma_end),
                u: r.u,
            });
        }
        if r.flags & msg::FEED_CUT != 0 {
            self.mon.check_open(r.end_step);
            let c = self.mon.on_end(r.end_step);
            self.closed(c);
            self.ended = true;
        }
    }

    /// What happened inside the interval of `r`, in step order: the step
    /// its hold passed tau* and the first exit of each set.
    fn events(&mut self, r: &IntervalReport) {
        let h = self.scn.plant.h;
        // On the stack: this runs for every report (no allocation per
        // interval on the core the observer shares with a spinner).
        let mut exits = [(0u64, 0usize); Level::ALL.len()];
        let mut n = 0;
        for i in 0..Level::ALL.len() {
            if r.first_exit[i] != NO_COMMAND && r.first_exit[i] <= r.end_step {
                exits[n] = (r.first_exit[i], i);
                n += 1;
            }
        }
        let exits = &mut exits[..n];
        exits.sort_unstable();
        // Before the next command took effect: at its effect step the close
        // counts a long hold itself (and the next command's delay first).
        let last_open = if r.flags & msg::FEED_CUT != 0 {
            r.end_step
        } else {
            r.end_step.saturating_sub(1)
        };
        for &mut (step, i) in exits {
            // The plant loop stops where the hold passes tau* and notes it
            // there, and notes it before an exit at that step.
            if let Some(d) = self.mon.open_deadline().filter(|&d| d <= step) {
                self.mon.check_open(d);
            }
            if self.seen.len() < EXCURSIONS_KEPT {
                self.seen
                    .push(Seen::at(&self.mon, h, step, Level::ALL[i], r.exit_sigma[i]));
            }
        }
        if let Some(d) = self.mon.open_deadline() {
            if d <= last_open {
                self.mon.check_open(d);
            }
        }
    }

    /// Record the interval `c` closed (the one of [`Self::current`] before
    /// the newest report).
    fn closed(&mut self, c: Closed) {
        let h = self.scn.plant.h;
        let i = c.interval;
        let Some(prev) = self.current else {
            return;
        };
        if let Some(k) = i.cmd.k {
            let r = SampleRecord {
                k,
                t: i.cmd.sample_step as f64 * h,
                x: prev.sigma_sampled,
                u: prev.u,
                steps: i.hold(),
            };
            self.stats.add(&r);
            let division = self.divisions.map(|d| d.classify(r.x).number());
            if let Some(rec) = self.sink() {
                rec.sample(SampleRow(r, division));
                rec.timing(TimingRow::of(&i, h, 0, 0));
            }
        }
        self.hist.record(&c, h, 0);
        if c.over_tau_star {
            if let Some(rec) = self.sink() {
                rec.violation(ViolationRow::of(&c, h, prev.sigma_end));
            }
        }
        if let (Some(b), Some(k)) = (c.box_grew, i.cmd.k) {
            self.box_history.push((k, b));
        }
    }

    /// Judge the run as the wire showed it; `wall_seconds` is the run's,
    /// `plant` whether its plant side is tauguard's own simulated plant.
    pub fn finish(
        self,
        mode: RunMode,
        wall_seconds: f64,
        premise: &Premise,
        plant: crate::report::PlantBounds,
    ) -> (LoopResult<MemoryRecords>, FeedCounts) {
        let end_step = self.current.map_or(0, |c| c.end_step);
        let final_x = self.current.map_or(f64::NAN, |c| c.sigma_end);
        let summary = self.stats.summarize(
            self.scn,
            mode,
            &self.watch,
            self.mon.counts(),
            final_x,
            end_step,
            wall_seconds,
        );
        let counters = Counters {
            non_finite_commands: self.feed.non_finite_commands,
            foreign_commands: self.feed.foreign_commands,
            ..Counters::default()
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
                commands: counters,
            },
        );
        let timing = self.hist.tables(self.mon.counts(), 0);
        (
            LoopResult {
                rec: self.rec,
                summary,
                verdict: j.verdict,
                timing,
                hist: self.hist,
                excursions: j.excursions,
                excursion_counts: j.counts,
                counters,
                watchdog: Watchdog {
                    periods: self.scn.watchdog_periods,
                    safe_command: self.scn.safe_command,
                    ..Default::default()
                },
                end_step,
            },
            self.feed,
        )
    }
}

/// Where the observer streamed its rows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StreamedRows {
    /// The folder.
    pub dir: std::path::PathBuf,
    /// Why finishing them failed (some files may be short), if it did.
    pub error: Option<String>,
}

/// A run as the observer judged it.
pub struct Observed {
    /// Its result, as a plant loop's (its rows in memory, unless streamed).
    pub result: LoopResult<MemoryRecords>,
    /// The folder its rows were streamed into (a plant side other than
    /// tauguard's own), and whether writing them failed.
    pub streamed: Option<StreamedRows>,
    /// Whether it kept the run's rows (streamed or in `result.rec`).
    pub kept_rows: bool,
    /// What went wrong with its rows that the run's summary must say.
    pub warnings: Vec<String>,
    /// What it counted of the wire.
    pub feed: FeedCounts,
    /// Whether the plant side said the run ended.
    pub ended: bool,
}

impl std::fmt::Debug for Observed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Observed")
            .field("verdict", &self.result.verdict.kind)
            .field("feed", &self.feed)
            .field("ended", &self.ended)
            .finish()
    }
}

/// Messages in one poll above which the observer polls again at once.
const BUSY_POLL: usize = 256;

/// Take what waits on `ports` every `every` until `done` is set (both
/// processes ended), then what is left.
pub fn watch(
    obs: &mut Observer<'_>,
    ports: &ObserverPorts,
    done: &std::sync::atomic::AtomicBool,
    every: std::time::Duration,
) {
    use std::sync::atomic::Ordering;
    while !done.load(Ordering::Acquire) {
        // A full poll means the plant side outpaces the sleep (lockstep
        // runs tens of times faster than real time): take the rest at once,
        // before the 4096-deep feed overflows.
        if obs.poll(ports) < BUSY_POLL {
            std::thread::sleep(every);
        }
    }
    obs.poll(ports);
}

/// Start the observer of `run` on a thread of its own (pinned to `core`):
/// its ports are open when this returns, so that nothing the processes
/// publish is missed. It takes the wire every `every` until `done` is set,
/// then judges the run against `scn`'s premise. With `stream_to` (a plant
/// side other than tauguard's own, which may record nothing) it writes the
/// run's rows into that folder as it goes ([`Observed::streamed`]);
/// without, it keeps none (tauguard's plant writes its own).
pub fn spawn(
    scn: Scenario,
    run: crate::transport::RunId,
    mode: RunMode,
    core: Option<usize>,
    done: std::sync::Arc<std::sync::atomic::AtomicBool>,
    every: std::time::Duration,
    stream_to: Option<std::path::PathBuf>,
) -> Result<std::thread::JoinHandle<Option<Observed>>, crate::transport::ChannelError> {
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let handle = std::thread::Builder::new()
        .name("tauguard-observer".into())
        .spawn(move || {
            if let Some(c) = core {
                crate::timing::pin_to_core(c);
            }
            let start = std::time::Instant::now();
            // iceoryx2's ports stay on the thread that opened them.
            let ports = match ObserverPorts::open(&run) {
                Ok(p) => {
                    let _ = ready_tx.send(Ok(()));
                    p
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return None;
                }
            };
            let mut obs = Observer::new(&scn, run.as_str());
            let mut warnings = Vec::new();
            let kept_rows = stream_to.is_some();
            match &stream_to {
                // tauguard's own plant writes every row itself, and
                // `launch::gather` keeps those: the observer's would be
                // thrown away, at ~40 % of its work per report.
                None => obs = obs.without_rows(),
                // Another plant side may record nothing: the rows go to
                // files as the run goes (in memory they would grow ~2 MB/s
                // in realtime), or stay in memory if the files cannot open.
                Some(dir) => {
                    if let Err(e) = obs.stream_rows(dir, core) {
                        warnings.push(format!(
                            "the observer could not write its rows into {} ({e}): it kept them in memory",
                            dir.display()
                        ));
                    }
                }
            }
            watch(&mut obs, &ports, &done, every);
            let ended = obs.ended();
            let premise = Premise::of(&scn);
            let stream = obs.take_stream();
            // Rows are streamed exactly for a plant side other than
            // tauguard's own plant process (whose simulated plant keeps
            // its declared bounds by construction).
            let plant = if kept_rows {
                crate::report::PlantBounds::Unseen
            } else {
                crate::report::PlantBounds::Kept
            };
            let (result, feed) =
                obs.finish(mode, start.elapsed().as_secs_f64(), &premise, plant);
            let streamed = stream.map(|(dir, files)| StreamedRows {
                error: files
                    .finish(&dir, &result.excursions)
                    .err()
                    .map(|e| e.to_string()),
                dir,
            });
            Some(Observed {
                result,
                streamed,
                kept_rows,
                warnings,
                feed,
                ended,
            })
        })
        .map_err(|_| crate::transport::ChannelError::Node)?;
    match ready_rx.recv() {
        Ok(Ok(())) => Ok(handle),
        Ok(Err(e)) => {
            let _ = handle.join();
            Err(e)
        }
        Err(_) => Err(crate::transport::ChannelError::Node),
    }
}

#[cfg(test)]
mod tests {
    //! The observer of the wire against the plant loop itself: fed the
    //! reports a loop published, it must judge the run as the loop did.

    use super::*;
    use crate::control::Law;
    use crate::engine::sim_device;
    use crate::plant_loop::sampled::{run_periodic, InProcess};
    use crate::plant_loop::PlantLoop;
    use crate::stop::StopFlag;

    /// `name` cut to about `steps` plant steps, with `extra` appended.
    fn scenario(name: &str, steps: f64, extra: &str) -> Scenario {
        let text = crate::scenario::BUILTIN
            .iter()
            .find(|(n, _)| *n == name)
            .unwrap()
            .1;
        let base = Scenario::parse(text, name).unwrap();
        let duration = (steps * base.plant.h).min(base.duration);
        let text: String = text
            .lines()
            .map(|l| {
                if l.starts_with("duration") {
                    format!("duration = {duration:e}")
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        Scenario::parse(&format!("{text}\n{extra}\n"), name).unwrap()
    }

    fn without_wall(s: &crate::report::Summary) -> crate::report::Summary {
        let mut s = s.clone();
        s.wall_seconds = 0.0;
        s.steps_per_second = 0.0;
        s.realtime_factor = 0.0;
        s
    }

    /// Run `scn` in process keeping the feed, observe it, compare.
    fn agree(scn: &Scenario) {
        let premise = Premise::of(scn);
        let mut src = InProcess::new(Law(scn.law), scn.plant.h, scn.safe_command);
        let mut lp = PlantLoop::new(scn, sim_device(scn), MemoryRecords::keeping_feed()).unwrap();
        lp.set_run_tag(msg::run_tag("obs"));
        run_periodic(&mut lp, &mut src, &StopFlag::never(), |_| {});
        let plant = lp.finish(RunMode::Sim, 0.0, &premise);
        let feed = plant.rec.feed.clone().unwrap();
        let mut o = Observer::new(scn, "obs");
        // One report of another run, refused and counted.
        let mut foreign = feed[0];
        foreign.run_tag ^= 1;
        o.report(&foreign);
        for r in &feed {
            o.report(r);
        }
        assert!(o.ended(), "{}: the last report ends the run", scn.name);
        let (obs, counts) = o.finish(
            RunMode::Sim,
            0.0,
            &premise,
            crate::report::PlantBounds::Kept,
        );
        let what = &scn.name;
        assert_eq!(counts.reports as usize, feed.len(), "{what}");
        assert_eq!((counts.gaps, counts.foreign), (0, 1), "{what}");
        assert_eq!(obs.rec.samples, plant.rec.samples, "{what}: samples");
        assert_eq!(obs.rec.timing, plant.rec.timing, "{what}: timing");
        assert_eq!(
            obs.rec.violations, plant.rec.violations,
            "{what}: violations"
        );
        assert_eq!(
            without_wall(&obs.summary),
            without_wall(&plant.summary),
            "{what}: summary"
        );
        assert_eq!(obs.verdict, plant.verdict, "{what}: verdict");
        assert_eq!(obs.end_step, plant.end_step, "{what}");
        // The feed carries the first exit of each set per interval and the
        // count of the others: where a set was left twice in one interval
        // (tau-star-insufficient's state rides its Div 4 bound to the last
        // bit, and rounding takes it across and back) the observer has
        // classified only the first.
        let (o, p) = (obs.excursion_counts, plant.excursion_counts);
        if feed.iter().any(|r| r.exits.iter().any(|&e| e > 1)) {
            assert!(
                o.assumption_broken <= p.assumption_broken
                    && o.model_error <= p.model_error
                    && o.controller <= p.controller,
                "{what}: excursion classes {o:?} vs {p:?}"
            );
        } else {
            assert_eq!(o, p, "{what}: excursion classes");
        }
        // The observer sees the first excursion of each set per interval:
        // each of its rows is one of the loop's, and the first of each set
        // is the loop's first.
        for e in &obs.excursions {
            assert!(plant.excursions.contains(e), "{what}: {e:?}");
        }
        for level in Level::ALL {
            let first = |v: &[crate::rows::ExcursionRow]| {
                v.iter().find(|e| e.level == level).map(|e| e.step)
            };
            assert_eq!(first(&obs.excursions), first(&plant.excursions), "{what}");
        }
        // Without rows it judges the same run the same way, and keeps none.
        let mut bare = Observer::new(scn, "obs").without_rows();
        for r in &feed {
            bare.report(r);
        }
        let (b, bare_counts) = bare.finish(
            RunMode::Sim,
            0.0,
            &premise,
            crate::report::PlantBounds::Kept,
        );
        assert_eq!(bare_counts, counts_of_own(&feed, &counts), "{what}");
        assert_eq!(
            without_wall(&b.summary),
            without_wall(&obs.summary),
            "{what}"
        );
        assert_eq!(b.verdict, obs.verdict, "{what}: verdict without rows");
        assert_eq!(b.excursions, obs.excursions, "{what}");
        assert_eq!(b.timing, obs.timing, "{what}: timing tables");
        assert!(
            b.rec.samples.is_empty() && b.rec.timing.is_empty() && b.rec.trajectory.is_empty(),
            "{what}: rows kept"
        );
    }

    /// `counts` without the one foreign report `agree` adds.
    fn counts_of_own(feed: &[IntervalReport], counts: &FeedCounts) -> FeedCounts {
        FeedCounts {
            reports: feed.len() as u64,
            foreign: 0,
            ..*counts
        }
    }

    #[test]
    fn the_observer_judges_every_builtin_as_the_loop_does() {
        for (name, _) in crate::scenario::BUILTIN {
            agree(&scenario(name, 300_000.0, ""));
        }
    }

    #[test]
    fn the_observer_judges_faulted_timing_as_the_loop_does() {
        for extra in [
            "[faults]\ndelay = { every = 1, by = 0.2 }",
            "[faults]\ndelay = { every = 7, by = 0.6 }\ndrop = { every = 11 }",
            "[faults]\nstretch = { every = 50, by = 1e6 }",
            "[faults]\nstretch = { every = 9, by = 0.5 }",
            "[faults]\ndrop = { every = 1 }",
        ] {
            for name in ["samg1", "lvb-bfa", "tau-star-insufficient"] {
                agree(&scenario(name, 400_000.0, extra));
            }
        }
    }
}
