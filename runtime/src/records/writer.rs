//! Recording off the hot path: a loop hands rows to a writer thread through
//! a bounded lock-free queue. A realtime loop never blocks on it: a row that
//! could not be queued is counted and reported, never silently lost; a
//! lockstep loop, which has no deadline, waits for room instead. The writer
//! polls the queue every 10 ms rather than blocking on it, so a push never
//! has a sleeping thread to wake (no futex syscall in the loop, no wake-up
//! on the loop's core) unless a lockstep loop found the queue full. It
//! writes whole lines, so a crash leaves a file that ends at a row
//! boundary, at most one poll behind. A lockstep loop may instead stage its
//! rows and format them itself while it waits for the controller
//! ([`Recorder::staging`]): the writer then only writes text.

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

/// What the loop hands the writer: a row to format, or rows it formatted
/// itself (the text of whole lines and how many).
enum Msg<T> {
    Row(T),
    Text(String, u64),
}

/// Rows a lockstep loop holds until it waits, and their text so far.
struct Staged<T> {
    rows: Vec<T>,
    text: String,
    lines: u64,
}

/// Staged text goes to the writer in pieces of about this size: a killed
/// plant loses at most this much, about a millisecond of a lockstep run.
const STAGED_TEXT: usize = 1 << 14;

/// A CSV file written by its own thread.
pub struct Recorder<T: CsvRow> {
    tx: Option<Sender<Msg<T>>>,
    overflow: Overflow,
    dropped: u64,
    staged: Option<Staged<T>>,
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
fn writer<T: CsvRow>(mut file: std::fs::File, rx: Receiver<Msg<T>>) -> io::Result<u64> {
    let mut buf = String::with_capacity(1 << 17);
    let mut written = 0u64;
    let mut pending = 0u64;
    let mut len = 0u64;
    let _ = writeln!(buf, "{}", T::HEADER);
    loop {
        let mut closed = false;
        loop {
            match rx.try_recv() {
                Ok(m) => {
                    match m {
                        Msg::Row(r) => {
                            r.write_row(&mut buf);
                            pending += 1;
                        }
                        Msg::Text(t, n) => {
                            buf.push_str(&t);
                            pending += n;
                        }
                    }
                    if buf.len() >= 1 << 16 {
                        crate::files::append_whole(&mut file, &mut len, buf.as_bytes())?;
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
            crate::files::append_whole(&mut file, &mut len, buf.as_bytes())?;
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
        let file = crate::files::create(path).map_err(|e| named(path, "creating", e))?;
        let (tx, rx) = bounded::<Msg<T>>(capacity.max(16));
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
            staged: None,
            handle: Some(handle),
            path: path.to_path_buf(),
        })
    }

    /// Hold rows until [`Recorder::format_staged`] rather than queue them:
    /// the loop formats its own rows when it has time (a lockstep plant
    /// waiting for `u_k`), and the writer's thread, on the core the
    /// controller spins on, only writes.
    pub fn staging(mut self) -> Self {
        self.staged = Some(Staged {
            rows: Vec::with_capacity(64),
            text: String::with_capacity(STAGED_TEXT + 4096),
            lines: 0,
        });
        self
    }

    /// Queue a row (or stage it). With [`Overflow::Drop`] it never blocks
    /// and a full queue counts the row as dropped; with [`Overflow::Block`]
    /// it waits.
    #[inline]
    pub fn push(&mut self, r: T) {
        match &mut self.staged {
            Some(s) => s.rows.push(r),
            None => self.send(Msg::Row(r), 1),
        }
    }

    /// Format the staged rows; their text goes to the writer once it is
    /// [`STAGED_TEXT`] long, or with `flush`.
    pub fn format_staged(&mut self, flush: bool) {
        let Some(s) = &mut self.staged else {
            return;
        };
        for r in s.rows.drain(..) {
            r.write_row(&mut s.text);
            s.lines += 1;
        }
        if s.lines > 0 && (flush || s.text.len() >= STAGED_TEXT) {
            let text = std::mem::replace(&mut s.text, String::with_capacity(STAGED_TEXT + 4096));
            let n = std::mem::take(&mut s.lines);
            self.send(Msg::Text(text, n), n);
        }
    }

    /// Hand the writer `m`, which holds `rows` rows.
    fn send(&mut self, m: Msg<T>, rows: u64) {
        if let Some(tx) = &self.tx {
            let sent = match self.overflow {
                Overflow::Drop => tx.try_send(m).is_ok(),
                Overflow::Block => match tx.try_send(m) {
                    Ok(()) => true,
                    Err(crossbeam_channel::TrySendError::Full(m)) => {
                        // Wake the writer rather than wait out its sleep.
                        if let Some(h) = &self.handle {
                            h.thread().unpark();
                        }
                        tx.send(m).is_ok()
                    }
                    Err(crossbeam_channel::TrySendError::Disconnected(_)) => false,
                },
            };
            if !sent {
                self.dropped += rows;
            }
        }
    }

    /// Rows dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Stop the writer, wait for it to write and sync everything.
    pub fn finish(mut self) -> io::Result<RecorderStats> {
        self.format_staged(true);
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
        // A loop that ends by unwinding still leaves its staged rows.
        self.format_staged(true);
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

    fn numbers(p: &Path) -> Vec<u64> {
        let text = std::fs::read_to_string(p).unwrap();
        assert_eq!(text.lines().next(), Some("n"));
        text.lines().skip(1).map(|l| l.parse().unwrap()).collect()
    }

    #[test]
    fn staged_rows_are_written_whole_in_order_when_finished_or_dropped() {
        let dir = std::env::temp_dir().join(format!("tg-stage-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("s.csv");
        let mut r = Recorder::spawn(&p, 16, None, Overflow::Block)
            .unwrap()
            .staging();
        let mut text_sent = false;
        for i in 0..50_000 {
            r.push(Row(i));
            if i % 3 == 0 {
                r.format_staged(false);
            }
            // Nothing is queued row by row: staged rows wait for a format.
            text_sent |= r.staged.as_ref().unwrap().lines == 0 && i % 3 == 0;
        }
        assert!(text_sent, "text never went to the writer before the end");
        // Rows pushed after the last format, and text under the threshold.
        assert!(!r.staged.as_ref().unwrap().rows.is_empty());
        let st = r.finish().unwrap();
        assert_eq!((st.written, st.dropped), (50_000, 0));
        assert_eq!(numbers(&p), (0..50_000).collect::<Vec<_>>());
        // Dropped without finish (a loop that unwinds): still every row.
        let mut r = Recorder::spawn(&p, 16, None, Overflow::Block)
            .unwrap()
            .staging();
        for i in 0..1000 {
            r.push(Row(i));
        }
        drop(r);
        assert_eq!(numbers(&p), (0..1000).collect::<Vec<_>>());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
