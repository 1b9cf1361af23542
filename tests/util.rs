//! Shared helpers of the integration tests: finding the binaries, a fresh
//! folder per test, a lock that keeps process tests from oversubscribing the
//! two cores, and running a process under a watchdog timeout.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

/// The `tauguard` binary: `CARGO_BIN_EXE_tauguard` when cargo set it,
/// `TAUGUARD_BIN` to override, else next to the test executable.
pub fn tauguard() -> PathBuf {
    if let Ok(p) = std::env::var("TAUGUARD_BIN") {
        return PathBuf::from(p);
    }
    if let Some(p) = option_env!("CARGO_BIN_EXE_tauguard") {
        return PathBuf::from(p);
    }
    let mut p = std::env::current_exe().expect("test exe");
    p.pop();
    if p.ends_with("deps") {
        p.pop();
    }
    p.join("tauguard")
}

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A shipped scenario file.
pub fn scenario(name: &str) -> PathBuf {
    root().join("scenarios").join(format!("{name}.toml"))
}

/// A fresh, empty folder for one test under `target/test-runs/`.
pub fn fresh_dir(name: &str) -> PathBuf {
    let d = root()
        .join("target")
        .join("test-runs")
        .join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create test dir");
    d
}

/// The machine-wide lock file of [`process_lock`].
pub const PROCESS_LOCK_FILE: &str = "/tmp/tauguard-tests.lock";

/// Held by every test that starts processes or runs the engine: the
/// machine has two cores and each run busy-polls two of them, so such tests
/// run one at a time, across test binaries and checkouts too (an `flock` on
/// [`PROCESS_LOCK_FILE`], released when the guard drops).
pub fn process_lock() -> nix::fcntl::Flock<std::fs::File> {
    let f = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(PROCESS_LOCK_FILE)
        .expect("open the test lock file");
    nix::fcntl::Flock::lock(f, nix::fcntl::FlockArg::LockExclusive)
        .unwrap_or_else(|(_, e)| panic!("lock {PROCESS_LOCK_FILE}: {e}"))
}

/// Wait for `child` up to `limit`; kill it and panic past that (a hung
/// process must fail the test, not hang CI).
pub fn wait_with_watchdog(child: &mut Child, limit: Duration, what: &str) -> ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(st) = child.try_wait().expect("try_wait") {
            return st;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what} did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Run `tauguard ARGS` to completion under a watchdog, capturing output.
pub fn run_tauguard(args: &[&str], limit: Duration) -> Output {
    let mut child = Command::new(tauguard())
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn tauguard");
    // Drain the pipes in threads so a chatty child cannot block on them.
    let mut so = child.stdout.take().expect("stdout");
    let mut se = child.stderr.take().expect("stderr");
    let t1 = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = std::io::Read::read_to_end(&mut so, &mut v);
        v
    });
    let t2 = std::thread::spawn(move || {
        let mut v = Vec::new();
        let _ = std::io::Read::read_to_end(&mut se, &mut v);
        v
    });
    let status = wait_with_watchdog(&mut child, limit, &format!("tauguard {args:?}"));
    Output {
        status,
        stdout: t1.join().unwrap_or_default(),
        stderr: t2.join().unwrap_or_default(),
    }
}

/// Panic with the captured output unless the command exited with `code`.
pub fn assert_code(out: &Output, code: i32) {
    if out.status.code() != Some(code) {
        panic!(
            "expected exit {code}, got {:?}\n--- stdout\n{}\n--- stderr\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

/// Read a JSON file.
pub fn json(path: &Path) -> serde_json::Value {
    let s = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&s).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A copy of a shipped scenario with some `key = value` lines replaced,
/// written into `dir`.
pub fn scenario_variant(dir: &Path, base: &str, name: &str, replace: &[(&str, &str)]) -> PathBuf {
    let mut text = std::fs::read_to_string(scenario(base)).expect("read scenario");
    for (from, to) in replace {
        assert!(text.contains(from), "{base}.toml has no {from:?}");
        text = text.replacen(from, to, 1);
    }
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).expect("write scenario");
    p
}

/// `tauguard run SCENARIO --mode MODE --out OUT --no-plot` under a watchdog.
pub fn run_mode(scn: &Path, mode: &str, out: &Path) -> Output {
    run_tauguard(
        &[
            "run",
            scn.to_str().unwrap(),
            "--mode",
            mode,
            "--out",
            out.to_str().unwrap(),
            "--no-plot",
        ],
        Duration::from_secs(180),
    )
}
