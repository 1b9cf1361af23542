//! Where a loop's records go: a [`Records`] sink takes every row as the loop
//! produces it. [`MemoryRecords`] keeps them (the in-process engine, sweeps,
//! replay); [`FileRecords`] streams them into the run folder through writer
//! threads (the plant processes).

pub mod intervals;
pub mod writer;

use std::io;
use std::path::Path;

use crate::histo::NsHistogram;
use crate::rows::{
    CsvRow, ExcursionRow, FaultRow, SampleRow, TimingRow, TrajectoryPoint, TrajectoryRow,
    ViolationRow,
};
use writer::{Overflow, Recorder, RecorderStats};

pub use crate::files::{default_run_dir, write_atomic, write_json, CsvStream};
pub use intervals::{Intervals, INTERVAL_SECONDS};

/// A sink for the rows of one run.
pub trait Records {
    /// A command interval closed: its sample (`samples.csv`).
    fn sample(&mut self, r: SampleRow);
    /// The plant's view of one command (`timing.csv`).
    fn timing(&mut self, r: TimingRow);
    /// A hold above `tau*` (`violations.csv`).
    fn violation(&mut self, r: ViolationRow);
    /// A point of the decimated trajectory (`trajectory.csv`).
    fn trajectory(&mut self, p: TrajectoryPoint);
    /// A fault injected (`faults.csv`).
    fn fault(&mut self, r: FaultRow);
    /// A command's interval closed: what the monitor's feed carries.
    /// Default: nothing.
    fn interval(&mut self, r: crate::transport::msg::IntervalReport) {
        let _ = r;
    }
    /// The loop is about to wait (a lockstep plant for `u_k`): work kept
    /// off the path between a command and the next state goes now.
    /// Default: nothing.
    fn idle(&mut self) {}
}

/// Every row, kept in memory.
#[derive(Debug, Clone, Default)]
pub struct MemoryRecords {
    /// `samples.csv`.
    pub samples: Vec<SampleRow>,
    /// `timing.csv`.
    pub timing: Vec<TimingRow>,
    /// `violations.csv`.
    pub violations: Vec<ViolationRow>,
    /// `trajectory.csv`.
    pub trajectory: Vec<TrajectoryPoint>,
    /// `faults.csv`.
    pub faults: Vec<FaultRow>,
    /// The monitor's feed, when asked for ([`MemoryRecords::keeping_feed`]).
    pub feed: Option<Vec<crate::transport::msg::IntervalReport>>,
}

impl Records for MemoryRecords {
    fn sample(&mut self, r: SampleRow) {
        self.samples.push(r);
    }
    fn timing(&mut self, r: TimingRow) {
        self.timing.push(r);
    }
    fn violation(&mut self, r: ViolationRow) {
        self.violations.push(r);
    }
    fn trajectory(&mut self, p: TrajectoryPoint) {
        self.trajectory.push(p);
    }
    fn fault(&mut self, r: FaultRow) {
        self.faults.push(r);
    }
    fn interval(&mut self, r: crate::transport::msg::IntervalReport) {
        if let Some(f) = &mut self.feed {
            f.push(r);
        }
    }
}

impl MemoryRecords {
    /// Records with room for `samples` samples and their timing rows, so
    /// a run does not copy them while it grows them (the engine runs a
    /// sample in well under a microsecond; doubling and copying the rows
    /// cost a tenth of that).
    pub fn for_samples(samples: u64) -> Self {
        let n = usize::try_from(samples).unwrap_or(0).saturating_add(2);
        MemoryRecords {
            samples: Vec::with_capacity(n),
            timing: Vec::with_capacity(n),
            ..Default::default()
        }
    }

    /// The same room for the trajectory (an observer keeps a point per
    /// command).
    pub fn with_trajectory_room(mut self) -> Self {
        self.trajectory.reserve(self.samples.capacity());
        self
    }

    /// Records that keep the monitor's feed too (one report per command).
    pub fn keeping_feed() -> Self {
        MemoryRecords {
            feed: Some(Vec::new()),
            ..Default::default()
        }
    }

    /// Write the files a [`FileRecords`] would have written, atomically.
    pub fn write(&self, dir: &Path, excursions: &[ExcursionRow]) -> io::Result<()> {
        use crate::rows::csv;
        write_atomic(
            &dir.join("samples.csv"),
            csv(self.samples.iter().copied()).as_bytes(),
        )?;
        write_atomic(
            &dir.join("timing.csv"),
            csv(self.timing.iter().copied()).as_bytes(),
        )?;
        write_atomic(
            &dir.join("violations.csv"),
            csv(self.violations.iter().copied()).as_bytes(),
        )?;
        write_atomic(
            &dir.join("trajectory.csv"),
            csv(self.trajectory.iter().copied().map(TrajectoryRow)).as_bytes(),
        )?;
        write_atomic(
            &dir.join("excursions.csv"),
            csv(excursions.iter().copied()).as_bytes(),
        )?;
        if !self.faults.is_empty() {
            write_atomic(
                &dir.join("faults.csv"),
                csv(self.faults.iter().copied()).as_bytes(),
            )?;
        }
        Ok(())
    }
}

/// Rows streamed into a run folder by writer threads.
pub struct FileRecords {
    feed: Option<crate::transport::feed::FeedPublisher>,
    feed_errors: u64,
    /// Reports held for the next [`Records::idle`] (lockstep), at most a
    /// few: one per interval closed since the loop last waited.
    feed_held: Option<Vec<crate::transport::msg::IntervalReport>>,
    samples: Recorder<SampleRow>,
    timing: Recorder<TimingRow>,
    violations: Recorder<ViolationRow>,
    trajectory: Recorder<TrajectoryRow>,
    faults: Option<Recorder<FaultRow>>,
    intervals: Option<Intervals>,
    /// The writers' core.
    core: Option<usize>,
}

/// The tags of the timing histograms, as `TimingHistograms::named` names
/// them in `plant.hlog`.
pub const TIMING_TAGS: [&str; 6] = [
    "hold_ns",
    "hold_wall_ns",
    "delay_ns",
    "period_ns",
    "age_ns",
    "transport_ns",
];

/// What each file's writer did, by file name.
pub type WriterStats = Vec<(String, RecorderStats)>;

impl FileRecords {
    /// Start the writers of `dir`, pinned to `core` (off the plant's core),
    /// with `overflow` as the full-queue policy; `faults.csv` only when the
    /// run injects faults.
    pub fn create(
        dir: &Path,
        core: Option<usize>,
        overflow: Overflow,
        faults: bool,
    ) -> io::Result<FileRecords> {
        Ok(FileRecords {
            feed: None,
            feed_held: None,
            feed_errors: 0,
            samples: Recorder::spawn(&dir.join("samples.csv"), 1 << 16, core, overflow)?,
            timing: Recorder::spawn(&dir.join("timing.csv"), 1 << 16, core, overflow)?,
            violations: Recorder::spawn(&dir.join("violations.csv"), 1 << 14, core, overflow)?,
            trajectory: Recorder::spawn(&dir.join("trajectory.csv"), 1 << 15, core, overflow)?,
            faults: if faults {
                Some(Recorder::spawn(
                    &dir.join("faults.csv"),
                    1 << 14,
                    core,
                    overflow,
                )?)
            } else {
                None
            },
            intervals: None,
            core,
        })
    }

    /// Keep interval histograms of the timing rows ([`Intervals`]); in
    /// realtime their archiver runs on the writers' core.
    pub fn with_intervals(mut self, mut intervals: Intervals) -> Self {
        intervals.start_archiver(self.core);
        self.intervals = Some(intervals);
        self
    }

    /// The interval histograms kept so far (taken: empty afterwards).
    pub fn take_intervals(&mut self) -> Vec<(&'static str, f64, f64, NsHistogram)> {
        self.intervals
            .as_mut()
            .map_or_else(Vec::new, Intervals::take)
    }

    /// Publish every closed interval on the monitor's feed too.
    pub fn with_feed(mut self, feed: crate::transport::feed::FeedPublisher) -> Self {
        self.feed = Some(feed);
        self
    }

    /// Hold the feed's reports and the rows until the loop waits
    /// ([`Records::idle`]), and format the rows then, on the loop's thread.
    ///
    /// Why: in lockstep, publishing a report (~0.2 us here) between
    /// `u_k`'s arrival and the next state lengthens every handshake;
    /// while the plant waits for the controller it costs nothing.
    /// Measured with `tauguard bench engine` on samg1: lockstep 37.7 M
    /// steps/s publishing at once, 45.1 without the feed at all. Rows
    /// formatted by the writers' threads take that time from the
    /// controller, whose core they share; formatted while the plant waits,
    /// they cost neither side.
    pub fn working_while_waiting(mut self) -> Self {
        self.feed_held = Some(Vec::with_capacity(8));
        self.samples = self.samples.staging();
        self.timing = self.timing.staging();
        self.violations = self.violations.staging();
        self.trajectory = self.trajectory.staging();
        self.faults = self.faults.map(Recorder::staging);
        self
    }

    /// Publish one report, counting a failure.
    fn publish(&mut self, r: crate::transport::msg::IntervalReport) {
        if let Some(f) = &self.feed {
            if f.send(r).is_err() {
                self.feed_errors += 1;
            }
        }
    }

    /// Publish the held reports.
    fn release_feed(&mut self) {
        let Some(mut held) = self.feed_held.take() else {
            return;
        };
        for r in held.drain(..) {
            self.publish(r);
        }
        self.feed_held = Some(held);
    }

    /// Reports the feed could not publish.
    pub fn feed_errors(&self) -> u64 {
        self.feed_errors
    }

    /// Stop the writers, wait until every row is on disk, and write
    /// `excursions.csv` (classified at the end of the run).
    pub fn finish(mut self, dir: &Path, excursions: &[ExcursionRow]) -> io::Result<WriterStats> {
        self.release_feed();
        let mut stats = vec![
            ("samples.csv".to_string(), self.samples.finish()?),
            ("timing.csv".to_string(), self.timing.finish()?),
            ("violations.csv".to_string(), self.violations.finish()?),
            ("trajectory.csv".to_string(), self.trajectory.finish()?),
        ];
        if let Some(f) = self.faults {
            stats.push(("faults.csv".to_string(), f.finish()?));
        }
        write_atomic(
            &dir.join("excursions.csv"),
            crate::rows::csv(excursions.iter().copied()).as_bytes(),
        )?;
        Ok(stats)
    }
}

impl Records for FileRecords {
    fn sample(&mut self, r: SampleRow) {
        self.samples.push(r);
    }
    fn timing(&mut self, r: TimingRow) {
        if let Some(i) = &mut self.intervals {
            i.record(&r);
        }
        self.timing.push(r);
    }
    fn violation(&mut self, r: ViolationRow) {
        self.violations.push(r);
    }
    fn trajectory(&mut self, p: TrajectoryPoint) {
        self.trajectory.push(TrajectoryRow(p));
    }
    fn fault(&mut self, r: FaultRow) {
        if let Some(f) = &mut self.faults {
            f.push(r);
        }
    }
    fn interval(&mut self, r: crate::transport::msg::IntervalReport) {
        match &mut self.feed_held {
            Some(held) if self.feed.is_some() => held.push(r),
            _ => self.publish(r),
        }
    }
    fn idle(&mut self) {
        self.release_feed();
        self.samples.format_staged(false);
        self.timing.format_staged(false);
        self.violations.format_staged(false);
        self.trajectory.format_staged(false);
        if let Some(f) = &mut self.faults {
            f.format_staged(false);
        }
    }
}

/// The rows of one file, written whole (header included).
pub fn csv_file<T: CsvRow>(path: &Path, rows: impl IntoIterator<Item = T>) -> io::Result<()> {
    write_atomic(path, crate::rows::csv(rows).as_bytes())
}
