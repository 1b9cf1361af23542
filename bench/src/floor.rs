//! The physical floor of a two-process exchange on this machine: a
//! cache-line ping-pong through one shared-memory page, both sides busy-polling.
//!
//! The timing side creates a file in `/dev/shm` (a tmpfs: the page is plain
//! memory), both processes map it with memmap2, and the two sides hand one
//! 64-bit counter back and forth on one cache line: the timing side writes
//! an odd value, the echoing side answers with the next even one. Nothing a
//! transport does can be cheaper than this, so every transport result of
//! `tauguard bench transport` and `bench engine` is also printed as a ratio
//! to it. The one module of the bench crate allowed `unsafe` (mapping a file
//! that another process writes).

use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use memmap2::MmapMut;

/// Bytes mapped: one page.
const PAGE: u64 = 4096;
/// Offset of the ping-pong counter (its own cache line).
const TURN: usize = 0;
/// Offset of the echoing side's "mapped and ready" word (another line, so
/// the start-up handshake never touches the measured line afterwards).
const READY: usize = 128;
/// The value that tells the echoing side to exit (odd, so it is a ping).
pub const FLOOR_FINAL: u64 = u64::MAX;

/// Which end of the ping-pong a [`FloorPage`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FloorRole {
    /// Creates the page, writes odd values, times the round trips.
    Ping,
    /// Maps the existing page and answers each odd value with the next even one.
    Pong,
}

/// One process's mapping of the shared page.
pub struct FloorPage {
    map: MmapMut,
    path: PathBuf,
    role: FloorRole,
    // Kept open for the mapping's lifetime (not needed by mmap, but it
    // documents who owns the file).
    _file: File,
}

/// Where the page lives: `/dev/shm` when the machine has it (tmpfs), else
/// the temporary folder.
pub fn page_path(id: &str) -> PathBuf {
    let shm = Path::new("/dev/shm");
    let dir = if shm.is_dir() {
        shm.to_path_buf()
    } else {
        std::env::temp_dir()
    };
    dir.join(format!("tauguard-floor-{id}"))
}

impl FloorPage {
    /// Map the page at `path`: the ping side creates it (zeroed), the pong
    /// side opens the existing one.
    pub fn open(path: &Path, role: FloorRole) -> std::io::Result<FloorPage> {
        let file = match role {
            FloorRole::Ping => {
                let f = OpenOptions::new()
                    .read(true)
                    .write(true)
                    .create_new(true)
                    .open(path)?;
                f.set_len(PAGE)?;
                f
            }
            FloorRole::Pong => OpenOptions::new().read(true).write(true).open(path)?,
        };
        if file.metadata()?.len() < PAGE {
            return Err(std::io::Error::other(format!(
                "{} is shorter than a page",
                path.display()
            )));
        }
        // SAFETY: the mapping is shared with exactly one other process (the
        // other end of this ping-pong), which changes it concurrently; that
        // is why this module never forms a `&` or `&mut` to the bytes and
        // only ever reads and writes them through `AtomicU64`s (see `word`).
        // The file is at least one page long (checked above) and nobody
        // truncates it while mapped: the ping side removes it only after
        // both mappings are dropped or the peer has exited.
        let map = unsafe { MmapMut::map_mut(&file)? };
        Ok(FloorPage {
            map,
            path: path.to_path_buf(),
            role,
            _file: file,
        })
    }

    /// The 64-bit word at byte `offset` of the page, as an atomic.
    fn word(&self, offset: usize) -> &AtomicU64 {
        assert!(offset.is_multiple_of(8) && offset + 8 <= self.map.len());
        let p = self.map.as_ptr().wrapping_add(offset) as *mut u64;
        // SAFETY: `p` is inside the mapping (asserted above) and 8-byte
        // aligned (the mapping is page-aligned and `offset` a multiple of 8);
        // the mapping lives as long as `self`, which the returned reference
        // borrows. Both processes access these bytes only through atomics,
        // so there is no data race, and `AtomicU64` has the layout of `u64`.
        unsafe { AtomicU64::from_ptr(p) }
    }

    /// Ping side: wait (sleeping 1 ms at a time) until the pong side has
    /// mapped the page, up to `timeout`; `alive` is asked whether the peer
    /// still lives.
    pub fn wait_ready(&self, timeout: Duration, mut alive: impl FnMut() -> bool) -> bool {
        let start = Instant::now();
        while self.word(READY).load(Ordering::Acquire) == 0 {
            if start.elapsed() > timeout || !alive() {
                return false;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        true
    }

    /// Ping side: send ping `i` (the value `2 i + 1`).
    #[inline]
    pub fn ping(&self, i: u64) {
        self.word(TURN).store(2 * i + 1, Ordering::Release);
    }

    /// Ping side: whether pong `i` (the value `2 i + 2`) has arrived.
    #[inline]
    pub fn ponged(&self, i: u64) -> bool {
        self.word(TURN).load(Ordering::Acquire) == 2 * i + 2
    }

    /// Ping side: tell the pong side to exit.
    pub fn finish(&self) {
        self.word(TURN).store(FLOOR_FINAL, Ordering::Release);
    }

    /// Pong side: say ready, then answer every ping until [`FLOOR_FINAL`],
    /// or until no ping came for `idle`. Returns the pongs sent.
    pub fn echo_until_final(&self, idle: Duration) -> std::io::Result<u64> {
        let turn = self.word(TURN);
        self.word(READY).store(1, Ordering::Release);
        let mut n = 0u64;
        let mut last = 0u64;
        let mut since = Instant::now();
        let mut polls = 0u32;
        loop {
            let v = turn.load(Ordering::Acquire);
            if v == FLOOR_FINAL {
                return Ok(n);
            }
            if v % 2 == 1 && v != last {
                turn.store(v + 1, Ordering::Release);
                last = v;
                n += 1;
                since = Instant::now();
                continue;
            }
            polls = polls.wrapping_add(1);
            if polls.is_multiple_of(4096) && since.elapsed() > idle {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::TimedOut,
                    format!("no ping within {idle:?}"),
                ));
            }
            std::hint::spin_loop();
        }
    }
}

impl Drop for FloorPage {
    fn drop(&mut self) {
        if self.role == FloorRole::Ping {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_is_shared_between_two_mappings() {
        let path = page_path(&format!("unit-{}", std::process::id()));
        let ping = FloorPage::open(&path, FloorRole::Ping).unwrap();
        let pong = FloorPage::open(&path, FloorRole::Pong).unwrap();
        let echo = std::thread::spawn(move || pong.echo_until_final(Duration::from_secs(5)));
        assert!(ping.wait_ready(Duration::from_secs(5), || true));
        for i in 0..1000 {
            assert!(!ping.ponged(i));
            ping.ping(i);
            let start = Instant::now();
            while !ping.ponged(i) {
                assert!(start.elapsed() < Duration::from_secs(5), "no pong {i}");
                std::hint::spin_loop();
            }
        }
        ping.finish();
        assert_eq!(echo.join().unwrap().unwrap(), 1000);
        drop(ping);
        assert!(!path.exists(), "the ping side removes the page");
    }
}
