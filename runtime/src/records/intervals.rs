//! Interval histograms of the commands' timing, one set per second of a
//! run, and (in realtime) the archiver thread that takes each full set off
//! the plant's loop so the loop never allocates for them.

use std::thread::JoinHandle;

use crossbeam_channel::{Receiver, Sender};

use super::TIMING_TAGS;
use crate::histo::NsHistogram;
use crate::rows::TimingRow;

/// One second per interval.
pub const INTERVAL_SECONDS: f64 = 1.0;

/// One interval's histograms, in [`TIMING_TAGS`] order.
type Set = Box<[NsHistogram; 6]>;
/// The archiver's keep: each interval's index and its encoded histograms.
type Archived = Vec<(u64, [Vec<u8>; 6])>;

/// Full sets the loop may hand over before the archiver catches up.
const ARCHIVE_QUEUE: usize = 1024;
/// Emptied sets waiting for the loop (and made before the run starts).
const SPARE_SETS: usize = 3;

/// Interval histograms of the commands' timing: one set per second of the
/// run, recorded from every row handed to `timing.csv` (before its queue,
/// so a row the queue dropped is still counted), with the values and the
/// conditions of the run's whole-run histograms, so the intervals of a tag
/// add up to them.
pub struct Intervals {
    h: f64,
    steps_per_interval: u64,
    realtime: bool,
    index: u64,
    current: Set,
    store: Store,
}

/// Where full sets go.
enum Store {
    /// Kept by the loop (lockstep: an allocation there costs no timing).
    Local(Vec<(u64, Set)>),
    /// Handed to the archiver, which encodes each set, empties it and hands
    /// it back: a new set allocates, and under `mlockall` the kernel faults
    /// in and locks its pages inside the loop (measured here: six `mmap`s
    /// in 0.6 ms at every second of a realtime run, the plant late by as
    /// much and the controller missing its samples).
    Archiver {
        full: Option<Sender<(u64, Set)>>,
        spare: Receiver<Set>,
        thread: Option<JoinHandle<Archived>>,
    },
}

fn new_set() -> Set {
    Box::default()
}

fn any_recorded(set: &Set) -> bool {
    set.iter().any(|h| !h.is_empty())
}

impl Intervals {
    /// Intervals of a run of plant step `h`, expected to last `seconds`.
    pub fn new(h: f64, seconds: f64, realtime: bool) -> Self {
        // Room for every interval of the run: no reallocation in the loop.
        let room = (seconds / INTERVAL_SECONDS).ceil().min(1e6) as usize + 2;
        Intervals {
            h,
            steps_per_interval: ((INTERVAL_SECONDS / h).round() as u64).max(1),
            realtime,
            index: 0,
            current: new_set(),
            store: Store::Local(Vec::with_capacity(room)),
        }
    }

    /// In realtime, start the archiver, pinned to `core` (off the plant's);
    /// a lockstep run keeps its sets itself.
    pub fn start_archiver(&mut self, core: Option<usize>) {
        if !self.realtime || matches!(self.store, Store::Archiver { .. }) {
            return;
        }
        let (full_tx, full_rx) = crossbeam_channel::bounded::<(u64, Set)>(ARCHIVE_QUEUE);
        let (spare_tx, spare_rx) = crossbeam_channel::bounded::<Set>(SPARE_SETS + 1);
        for _ in 0..SPARE_SETS {
            let _ = spare_tx.send(new_set());
        }
        let spawned = std::thread::Builder::new()
            .name("tauguard-intervals".into())
            .spawn(move || {
                if let Some(c) = core {
                    crate::timing::pin_to_core(c);
                }
                let mut archived = Vec::new();
                for (i, mut set) in full_rx {
                    archived.push((i, set.each_ref().map(NsHistogram::encode)));
                    set.iter_mut().for_each(NsHistogram::reset);
                    // The loop may have enough spares: then this one goes.
                    let _ = spare_tx.try_send(set);
                }
                archived
            });
        // Without a thread the loop keeps its sets itself, as in lockstep.
        if let Ok(t) = spawned {
            self.store = Store::Archiver {
                full: Some(full_tx),
                spare: spare_rx,
                thread: Some(t),
            };
        }
    }

    /// Close the current interval as `index` (when anything was recorded).
    fn close(&mut self) {
        let next = match &self.store {
            Store::Archiver { spare, .. } => spare.try_recv().unwrap_or_else(|_| new_set()),
            Store::Local(_) => new_set(),
        };
        let full = std::mem::replace(&mut self.current, next);
        if !any_recorded(&full) {
            return;
        }
        match &mut self.store {
            Store::Local(done) => done.push((self.index, full)),
            Store::Archiver { full: Some(tx), .. } => {
                // A full queue means the archiver stopped: keep nothing
                // rather than block the loop (the whole-run histograms
                // still count every row).
                let _ = tx.try_send((self.index, full));
            }
            Store::Archiver { full: None, .. } => {}
        }
    }

    /// Count the timing row `r` in its interval.
    pub(super) fn record(&mut self, r: &TimingRow) {
        use crate::rows::Status;
        if !matches!(r.status, Status::Applied | Status::Final) {
            return;
        }
        let end = r.effect_step + r.hold_steps;
        let index = end / self.steps_per_interval;
        if index > self.index {
            self.close();
            self.index = index;
        }
        let ns = |steps: u64| crate::rows::steps_ns(steps, self.h);
        let c = &mut self.current;
        c[0].record(r.hold_ns);
        if r.hold_wall_ns > 0 {
            c[1].record(r.hold_wall_ns);
        }
        c[2].record(ns(r.actuation_steps));
        if r.status == Status::Applied {
            c[3].record(ns(r.period_steps));
        }
        c[4].record(ns(r.age_steps));
        if self.realtime {
            c[5].record(r.transport_ns);
        }
    }

    /// Every non-empty interval: `(tag, start s, length s, histogram)`, in
    /// time order, the tags of one interval in [`TIMING_TAGS`] order.
    pub fn take(&mut self) -> Vec<(&'static str, f64, f64, NsHistogram)> {
        self.close();
        let sets: Vec<(u64, [NsHistogram; 6])> = match &mut self.store {
            Store::Local(done) => std::mem::take(done)
                .into_iter()
                .map(|(i, set)| (i, *set))
                .collect(),
            Store::Archiver { full, thread, .. } => {
                drop(full.take());
                let archived = thread
                    .take()
                    .and_then(|t| t.join().ok())
                    .unwrap_or_default();
                archived
                    .into_iter()
                    .map(|(i, enc)| (i, enc.map(|b| NsHistogram::decode(&b).unwrap_or_default())))
                    .collect()
            }
        };
        let len = self.steps_per_interval as f64 * self.h;
        let mut out = Vec::new();
        for (i, set) in sets {
            for (tag, h) in TIMING_TAGS.iter().zip(set) {
                if !h.is_empty() {
                    out.push((*tag, i as f64 * len, len, h));
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rows::Status;

    fn row(effect_step: u64, hold_steps: u64) -> TimingRow {
        TimingRow {
            k: effect_step / 100,
            state_step: effect_step,
            status: Status::Applied,
            effect_step,
            hold_steps,
            hold_ns: hold_steps * 1000,
            hold_wall_ns: hold_steps * 1000 + 7,
            actuation_steps: 20,
            period_steps: hold_steps,
            age_steps: hold_steps + 20,
            transport_ns: 600 + effect_step % 13,
        }
    }

    /// The archiver gives back exactly what the loop's own store keeps,
    /// interval by interval and tag by tag, and reuses its sets.
    #[test]
    fn the_archiver_keeps_what_the_loop_would_keep() {
        let h = 1e-6;
        let mut local = Intervals::new(h, 5.0, true);
        let mut archived = Intervals::new(h, 5.0, true);
        archived.start_archiver(None);
        assert!(matches!(archived.store, Store::Archiver { .. }));
        // 4.5 s of 100-step holds: five intervals.
        for k in 0..45_000u64 {
            let r = row(k * 100, 100 + k % 3);
            local.record(&r);
            archived.record(&r);
        }
        let a = local.take();
        let b = archived.take();
        assert_eq!(a.len(), 5 * 6);
        assert_eq!(a.len(), b.len());
        for ((ta, sa, la, ha), (tb, sb, lb, hb)) in a.iter().zip(&b) {
            assert_eq!((ta, sa, la), (tb, sb, lb));
            assert_eq!(ha.percentiles(), hb.percentiles(), "{ta} at {sa} s");
        }
    }
}
