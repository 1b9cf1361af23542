//! A stop that works in every phase of a command: once SIGINT or SIGTERM
//! has been requested, the work after the loop (gathering, plotting,
//! printing) gets a short grace to finish; past it the process removes its
//! partial `*.tmp` files and exits 130, whatever it was doing.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use tauguard::stop::StopFlag;

/// How long the work after a stop request may take before the process ends.
pub const GRACE: Duration = Duration::from_secs(3);

/// Watch `stop` from a thread of its own until the process exits.
pub fn after_stop_exit_within(stop: &StopFlag, dir: &Path, grace: Duration) {
    let (stop, dir): (StopFlag, PathBuf) = (stop.clone(), dir.to_path_buf());
    let _ = std::thread::Builder::new()
        .name("tauguard-stop-guard".into())
        .spawn(move || {
            while !stop.requested() {
                std::thread::sleep(Duration::from_millis(20));
            }
            let at = Instant::now();
            while at.elapsed() < grace {
                std::thread::sleep(Duration::from_millis(20));
            }
            remove_partials(&dir);
            eprintln!(
                "tauguard: stopped by a signal; the run folder {} keeps what was written",
                dir.display()
            );
            tauguard::exit::exit_now(tauguard::exit::INTERRUPTED);
        });
}

/// The command's exit code when a stop was requested while it worked
/// after its loop (130), said on stderr: a stop that came when the work was
/// nearly done, before the guard's grace ran out, is still a stop.
pub fn interrupted(stop: &StopFlag) -> Option<u8> {
    stop.requested().then(|| {
        eprintln!(
            "tauguard: stopped by a signal after the run ended (its records are whole; what came after may be missing)"
        );
        tauguard::exit::INTERRUPTED
    })
}

/// Remove the `*.tmp` files a write in progress left in `dir`.
pub fn remove_partials(dir: &Path) {
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.extension().is_some_and(|x| x == "tmp") {
                let _ = std::fs::remove_file(&p);
            }
        }
    }
}
