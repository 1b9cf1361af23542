//! The domain's iceoryx2 node counter (`/dev/shm/<prefix><hash>_node.0_10_0.global_mgmt`,
//! world-writable as iceoryx2 0.10 makes it): private to the run's user, and
//! a corrupt, truncated or foreign one never stops a run silently nor hangs
//! it. Every test runs in an iceoryx2 domain of its own (prefix and root),
//! under a watchdog.

use std::io::Write;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

use crate::util::*;

const NOBODY: u32 = 65534;
/// Far above a short lockstep run; a hang is what it catches.
const WATCHDOG: Duration = Duration::from_secs(120);

/// An iceoryx2 domain of one test: its prefix, its root, its counter file.
struct Domain {
    prefix: String,
    root: PathBuf,
    counter: PathBuf,
}

impl Domain {
    fn new(dir: &Path, tag: &str) -> Domain {
        use iceoryx2::prelude::SemanticString as _;
        let prefix = format!("tgsec{tag}{}_", std::process::id());
        let root = dir.join("iox2");
        let mut c = iceoryx2::config::Config::default();
        c.global.prefix =
            iceoryx2::prelude::FileName::new(prefix.as_bytes()).expect("a valid prefix");
        let counter = Path::new("/dev/shm").join(tauguard::transport::counter::file_name(&c));
        let _ = std::fs::remove_file(&counter);
        Domain {
            prefix,
            root,
            counter,
        }
    }

    /// `tauguard ARGS` in this domain, under the watchdog.
    fn tauguard(&self, args: &[&str]) -> Output {
        let mut child = Command::new(tauguard())
            .args(args)
            .env(tauguard::transport::PREFIX_ENV, &self.prefix)
            .env(tauguard::transport::ROOT_ENV, &self.root)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn tauguard");
        // Drained in threads, so that a chatty child cannot block on a pipe.
        let drain = |mut r: Box<dyn std::io::Read + Send>| {
            std::thread::spawn(move || {
                let mut v = Vec::new();
                let _ = r.read_to_end(&mut v);
                v
            })
        };
        let so = drain(Box::new(child.stdout.take().expect("stdout")));
        let se = drain(Box::new(child.stderr.take().expect("stderr")));
        let status = wait_with_watchdog(&mut child, WATCHDOG, &format!("tauguard {args:?}"));
        Output {
            status,
            stdout: so.join().unwrap_or_default(),
            stderr: se.join().unwrap_or_default(),
        }
    }

    /// A short lockstep run of samg1 into `out`.
    fn run(&self, out: &Path) -> Output {
        self.tauguard(&[
            "run",
            "samg1",
            "--duration",
            "0.05",
            "--no-plot",
            "--quiet",
            "--force",
            "--out",
            out.to_str().unwrap(),
        ])
    }

    /// The counter's bytes, mode and owner.
    fn counter(&self) -> (Vec<u8>, u32, u32) {
        let m = std::fs::symlink_metadata(&self.counter)
            .unwrap_or_else(|e| panic!("{}: {e}", self.counter.display()));
        let bytes = std::fs::read(&self.counter).unwrap_or_default();
        (bytes, m.mode() & 0o7777, m.uid())
    }

    /// Overwrite the counter with `bytes` (its mode and owner kept).
    fn write_counter(&self, bytes: &[u8]) {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .truncate(true)
            .open(&self.counter)
            .unwrap_or_else(|e| panic!("{}: {e}", self.counter.display()));
        f.write_all(bytes).unwrap();
    }
}

impl Drop for Domain {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.counter);
        // The rest of the domain's shared memory (a run removes its own).
        if let Ok(d) = std::fs::read_dir("/dev/shm") {
            for e in d.flatten() {
                if e.file_name().to_string_lossy().starts_with(&self.prefix) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }
}

/// iceoryx2 0.10's version as its counter holds it (`major << 32 | minor
/// << 16 | patch`, native endian), then a count.
fn version_bytes() -> [u8; 8] {
    (10u64 << 16).to_ne_bytes()
}

fn is_root() -> bool {
    nix::unistd::geteuid().is_root()
}

/// All a run said: its stderr and its processes' logs.
fn said(out: &Output, run: &Path) -> String {
    let mut t = String::from_utf8_lossy(&out.stderr).into_owned();
    for log in ["plant.log", "controller.log"] {
        t.push_str(&std::fs::read_to_string(run.join(log)).unwrap_or_default());
    }
    t
}

/// The counter iceoryx2 0.10 would leave world-writable is made by the
/// run, 0600 and its user's, and one iceoryx2 made 0666 (a Python wire of
/// the same user, a raw iceoryx2 program) is made 0600 by the next run;
/// another user can then neither write nor read it.
#[test]
fn a_run_makes_its_domains_node_counter_private_to_its_user() {
    let _g = process_lock();
    let dir = fresh_dir("shm-private");
    let d = Domain::new(&dir, "p");
    assert!(!d.counter.exists());
    let run = dir.join("run");
    let out = d.run(&run);
    assert_code(&out, 0);
    let (bytes, mode, uid) = d.counter();
    assert_eq!(mode, 0o600, "{} is mode {mode:o}", d.counter.display());
    assert_eq!(uid, nix::unistd::geteuid().as_raw());
    assert_eq!(bytes.len(), 16);
    assert_eq!(bytes[..8], version_bytes());
    // As iceoryx2 leaves it when it makes the file itself.
    std::fs::set_permissions(&d.counter, std::fs::Permissions::from_mode(0o666)).unwrap();
    assert_code(&d.run(&run), 0);
    assert_eq!(d.counter().1, 0o600);
    if is_root() {
        for (what, script) in [("write", ": >> \"$1\""), ("read", "cat \"$1\" > /dev/null")] {
            let st = Command::new("sh")
                .args(["-c", script, "sh", d.counter.to_str().unwrap()])
                .uid(NOBODY)
                .gid(NOBODY)
                .stderr(Stdio::null())
                .status()
                .unwrap();
            assert!(!st.success(), "nobody could {what} {}", d.counter.display());
        }
    }
}

/// 16 bytes of 0xff (a version iceoryx2 refuses: every later run of the
/// domain failed at once, exit 5) in this user's counter: the next run
/// makes it anew, says so, and holds.
#[test]
fn a_node_counter_overwritten_with_ff_bytes_is_made_anew_and_the_next_run_holds() {
    let _g = process_lock();
    let dir = fresh_dir("shm-ff");
    let d = Domain::new(&dir, "f");
    let run = dir.join("run");
    assert_code(&d.run(&run), 0);
    d.write_counter(&[0xff; 16]);
    let out = d.run(&run);
    assert_code(&out, 0);
    let t = said(&out, &run);
    assert!(t.contains("node counter") && t.contains("made anew"), "{t}");
    let (bytes, mode, _) = d.counter();
    assert_eq!(bytes[..8], version_bytes());
    assert_eq!(mode, 0o600);
}

/// A counter truncated to 0 bytes (iceoryx2 0.10 retried its zero-sized
/// mapping forever: every later run hung before it started), and one left
/// 0 bytes and unreadable (0200) by a process that died making it: the
/// next run makes it anew and holds, within the watchdog.
#[test]
fn a_node_counter_truncated_to_0_bytes_is_made_anew_and_the_next_run_holds() {
    let _g = process_lock();
    let dir = fresh_dir("shm-trunc");
    let d = Domain::new(&dir, "t");
    let run = dir.join("run");
    assert_code(&d.run(&run), 0);
    d.write_counter(&[]);
    assert_eq!(d.counter().0.len(), 0);
    let out = d.run(&run);
    assert_code(&out, 0);
    assert!(said(&out, &run).contains("made anew"));
    assert_eq!(d.counter().0[..8], version_bytes());
    // Half made: 0 bytes, write-only, as iceoryx2 makes it before it writes.
    d.write_counter(&[]);
    std::fs::set_permissions(&d.counter, std::fs::Permissions::from_mode(0o200)).unwrap();
    let out = d.run(&run);
    assert_code(&out, 0);
    assert!(said(&out, &run).contains("made anew"));
    let (bytes, mode, _) = d.counter();
    assert_eq!(
        (bytes[..8].to_vec(), mode),
        (version_bytes().to_vec(), 0o600)
    );
}

/// A counter another user made first (here `nobody`'s, 0666: the state
/// iceoryx2 0.10 leaves it in), corrupt or truncated: this user cannot make
/// it private nor remove it, so the run is refused at once, exit 5, naming
/// the file and its owner; never a hang, and the file is left as it was.
#[test]
fn a_node_counter_of_another_user_is_refused_at_once_with_exit_5_truncated_or_not() {
    assert!(
        is_root(),
        "this test needs root (it makes a file of the user nobody); run the suite as root"
    );
    let _g = process_lock();
    let dir = fresh_dir("shm-foreign");
    let d = Domain::new(&dir, "o");
    let run = dir.join("run");
    for content in [vec![0xffu8; 16], Vec::new()] {
        let _ = std::fs::remove_file(&d.counter);
        std::fs::write(&d.counter, &content).unwrap();
        std::fs::set_permissions(&d.counter, std::fs::Permissions::from_mode(0o666)).unwrap();
        nix::unistd::chown(
            &d.counter,
            Some(nix::unistd::Uid::from_raw(NOBODY)),
            Some(nix::unistd::Gid::from_raw(NOBODY)),
        )
        .unwrap();
        let out = d.run(&run);
        assert_code(&out, 5);
        let t = said(&out, &run);
        let name = d
            .counter
            .file_name()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        assert!(
            t.contains(&name) && t.contains("uid 65534") && t.contains("TAUGUARD_IOX2_PREFIX"),
            "{t}"
        );
        let (bytes, mode, uid) = d.counter();
        assert_eq!((bytes, mode, uid), (content, 0o666, NOBODY));
    }
}
