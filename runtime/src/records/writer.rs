//! Recording off the hot path: a loop hands rows to a writer thread through
//! a bounded lock-free queue. A realtime loop never blocks on it: a row that
//! could not be queued is counted and reported, never silently lost; a
//! lockstep loop, which has no deadline, waits for room instead. The writer
//! polls the queue every 10 ms rather than blocking on it, so a push never
//! has a sleeping thread to wake (no futex syscall in the loop, no wake-up
//! on the loop's core) unless a lockstep loop found the queue full. It
//! writes whole lines, so a crash leaves a file that ends at a row
//! boundary, at most one poll behind.

use std::fmt::Write as _;
use std::io;
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam_channel::{bounded, Receiver, Sender, TryRecvError};

pub use crate::rows::CsvRow;

/// What a full queue does to a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Overflow {
    /// Drop it and count it (realtime: the loop must not wait).
    Drop,
    /// Wait for room (lockstep: every row must be kept).
    Block,
}

/// What a recorder did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RecorderStats {
    /// Rows written.
    pub written: u64,
    /// Rows the loop could not queue (queue full): lost, and counted.
    pub dropped: u64,
}

/// A CSV file written by its own thread.
pub struct Recorder<T: CsvRow> {
    tx: Option<Sender<T>>,
    overflow: Overflow,
    dropped: u64,
    handle: Option<JoinHandle<io::Result<u64>>>,
    path: PathBuf,
}

/// An i/o error that names the file it happened to (the OS's own does not).
fn named(path: &Path, doing: &str, e: io::Error) -> io::Error {
    io::Error::new(e.kind(), format!("{doing} {}: {e}", path.display()))
}

/// How often the writer looks at its queue.
pub const POLL: Duration = Duration::from_millis(10);

/// The writer thread: rows in whole lines; a write that fails (a full
/// disk) is cut back to the last whole row and ends the writer with the
/// error, the rows it held uncounted as written.
fn writer<T: CsvRow>(mut file: std::fs::File, rx: Receiver<T>) -> io::Result<u64> {
    let mut buf = String::with_capacity(1 << 17);
    let mut written = 0u64;
    let mut pending = 0u64;
    let mut len = 0u64;
    let _ = writeln!(buf, "{}", T::HEADER);
    loop {
        let mut closed = false;
        loop {
            match rx.try_recv() {
                Ok(r) => {
                    r.write_row(&mut buf);
                    pending += 1;
                    if buf.len() >= 1 << 16 {
                        super::files::append_whole(&mut file, &mut len, buf.as_bytes())?;
                        written += pending;
                        pending = 0;
                        buf.clear();
                    }
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    closed = true;
                    break;
                }
            }
        }
        if !buf.is_empty() {
            super::files::append_whole(&mut file, &mut len, buf.as_bytes())?;
            written += pending;
            pending = 0;
            buf.clear();
        }
        if closed {
            break;
        }
        // Sleep rather than block on the queue: a blocked writer would be
        // woken by the next push, a futex call on the loop's path and a
        // context switch on a core a spinner occupies, for every few rows
        // of a lockstep run. A loop that finds the queue full (lockstep:
        // it waits for room) or that is done unparks it.
        std::thread::park_timeout(POLL);
    }
    file.sync_all()?;
    Ok(written)
}

impl<T: CsvRow> Recorder<T> {
    /// Create `path` and start its writer thread with a queue of
    /// `capacity` rows, pinned to `core` when given (keep it off the
    /// plant's core: the plant spins there and every preemption is a late
    /// step).
    pub fn spawn(
        path: &Path,
        capacity: usize,
        core: Option<usize>,
        overflow: Overflow,
    ) -> io::Result<Self> {
        let file = std::fs::File::create(path).map_err(|e| named(path, "creating", e))?;
        let (tx, rx) = bounded::<T>(capacity.max(16));
        let handle = std::thread::Builder::new()
            .name("tauguard-recorder".into())
            .spawn(move || {
                if let Some(core) = core {
                    crate::timing::pin_to_core(core);
                }
                writer(file, rx)
            })?;
        Ok(Recorder {
            tx: Some(tx),
            overflow,
            dropped: 0,
            handle: Some(handle),
            path: path.to_path_buf(),
        })
    }

    /// Queue a row. With [`Overflow::Drop`] it never blocks and a full
    /// queue counts the row as dropped; with [`Overflow::Block`] it waits.
    #[inline]
    pub fn push(&mut self, r: T) {
        if let Some(tx) = &self.tx {
            let sent = match self.overflow {
                Overflow::Drop => tx.try_send(r).is_ok(),
                Overflow::Block => match tx.try_send(r) {
                    Ok(()) => true,
                    Err(crossbeam_channel::TrySendError::Full(r)) => {
                        // Wake the writer rather than wait out its sleep.
                        if let Some(h) = &self.handle {
                            h.thread().unpark();
                        }
                        tx.send(r).is_ok()
                    }
                    Err(crossbeam_channel::TrySendError::Disconnected(_)) => false,
                },
            };
            if !sent {
                self.dropped += 1;
            }
        }
    }

    /// Rows dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Stop the writer, wait for it to write and sync everything.
    pub fn finish(mut self) -> io::Result<RecorderStats> {
        self.tx.take();
        let written = match self.handle.take() {
            Some(h) => {
                // Out of its sleep: the queue is closed, it writes the rest.
                h.thread().unpark();
                h.join()
                    .map_err(|_| {
                        io::Error::other(format!("recorder of {} panicked", self.path.display()))
                    })?
                    .map_err(|e| named(&self.path, "writing", e))?
            }
            None => 0,
        };
        Ok(RecorderStats {
            written,
            dropped: self.dropped,
        })
    }
}

impl<T: CsvRow> Drop for Recorder<T> {
    fn drop(&mut self) {
        self.tx.take();
        if let Some(h) = self.handle.take() {
            h.thread().unpark();
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Row(u64);
    impl CsvRow for Row {
        const HEADER: &'static str = "n";
        fn write_row(&self, out: &mut String) {
            let _ = writeln!(out, "{}", self.0);
        }
    }

    #[test]
    fn every_row_is_written_or_counted() {
        let dir = std::env::temp_dir().join(format!("tg-rec-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("r.csv");
        // A tiny queue and a burst: some rows must be dropped, all are accounted for.
        let mut r = Recorder::spawn(&p, 16, None, Overflow::Drop).unwrap();
        for i in 0..100_000 {
            r.push(Row(i));
        }
        let st = r.finish().unwrap();
        // The writer sleeps 10 ms between polls and the burst takes far
        // less: rows were dropped, and counted.
        assert!(st.dropped > 0 && st.written >= 16, "{st:?}");
        assert_eq!(st.written + st.dropped, 100_000);
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(text.lines().count() as u64, st.written + 1);
        // Rows that made it are in order.
        let v: Vec<u64> = text.lines().skip(1).map(|l| l.parse().unwrap()).collect();
        assert!(v.windows(2).all(|w| w[0] < w[1]));
        // Blocking: nothing is dropped.
        let mut r = Recorder::spawn(&p, 16, None, Overflow::Block).unwrap();
        for i in 0..100_000 {
            r.push(Row(i));
        }
        let st = r.finish().unwrap();
        assert_eq!((st.written, st.dropped), (100_000, 0));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
