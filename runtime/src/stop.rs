//! Orderly stop on SIGINT and SIGTERM: the signal only sets a flag (via
//! signal-hook, async-signal-safe), and the loops poll it. How the run then
//! ends is [`crate::outcome`]'s.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// A stop request flag shared with the signal handler.
#[derive(Debug, Clone)]
pub struct StopFlag(Arc<AtomicUsize>);

impl StopFlag {
    /// Install handlers for SIGINT and SIGTERM that set the flag (to the
    /// signal's number). Installing twice is harmless.
    pub fn install() -> std::io::Result<StopFlag> {
        let f = Arc::new(AtomicUsize::new(0));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register_usize(sig, Arc::clone(&f), sig as usize)?;
        }
        Ok(StopFlag(f))
    }

    /// A flag no signal sets (tests, benches).
    pub fn never() -> StopFlag {
        StopFlag(Arc::new(AtomicUsize::new(0)))
    }

    /// Whether a stop was requested. One relaxed load: cheap enough for a
    /// 1 us loop.
    #[inline(always)]
    pub fn requested(&self) -> bool {
        self.0.load(Ordering::Relaxed) != 0
    }

    /// The signal that requested the stop.
    pub fn signal(&self) -> Option<i32> {
        match self.0.load(Ordering::Relaxed) {
            0 => None,
            s => Some(s as i32),
        }
    }

    /// Request a stop from code (as if `signal` had arrived).
    pub fn request(&self, signal: i32) {
        self.0.store(signal.max(1) as usize, Ordering::Relaxed);
    }
}
