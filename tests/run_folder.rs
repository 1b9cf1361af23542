//! The run folder rule (tauguard::run_folder, README "A run folder"): no
//! command removes or overwrites an entry tauguard did not write, a folder
//! a live command holds is refused, and records are private by default.

use std::collections::BTreeMap;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

use crate::util::*;

const T: Duration = Duration::from_secs(120);

/// Every entry under `dir` (not following links): its bytes, `dir/` for a
/// folder, `-> target` for a link.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let md = std::fs::symlink_metadata(&p).unwrap();
            let rel = p.strip_prefix(dir).unwrap().to_path_buf();
            if md.is_symlink() {
                let t = std::fs::read_link(&p).unwrap();
                out.insert(rel, format!("-> {}", t.display()).into_bytes());
            } else if md.is_dir() {
                out.insert(rel, b"dir/".to_vec());
                stack.push(p);
            } else {
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// A user's folder: a scenario of theirs, notes, a source tree, a
/// `summary.json` that is a folder, a link: everything the old `--force`
/// took for a run folder's.
fn users_folder(at: &Path) -> PathBuf {
    std::fs::create_dir_all(at.join("src/deep")).unwrap();
    std::fs::copy(scenario("samg1"), at.join("scenario.toml")).unwrap();
    std::fs::write(at.join("notes.txt"), "my notes\n").unwrap();
    std::fs::write(at.join("src/main.rs"), "fn main() {}\n").unwrap();
    std::fs::write(at.join("src/deep/data.bin"), [0u8, 1, 2, 255]).unwrap();
    std::fs::create_dir_all(at.join("summary.json")).unwrap();
    std::fs::write(at.join("summary.json/keep"), "mine").unwrap();
    std::os::unix::fs::symlink("notes.txt", at.join("link")).unwrap();
    at.to_path_buf()
}

/// `tauguard ARGS` with `env` set, under a watchdog.
fn run_with_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    run_tauguard_env(args, env, T)
}

/// A short realtime run of samg1-rt into `out` (a source for replay).
fn realtime_run(out: &Path) {
    let r = run_tauguard(
        &[
            "run",
            "samg1-rt",
            "--mode",
            "realtime",
            "--duration",
            "0.3",
            "--no-plot",
            "--out",
            out.to_str().unwrap(),
        ],
        T,
    );
    assert_code(&r, 0);
}

/// The repro and every other command that writes a folder: each
/// refuses a user's folder with exit 2, naming its first entry, and leaves
/// every byte of it as it was (the old `--force` emptied any folder with a
/// `scenario.toml` or a `summary.json`, even a folder of that name).
#[test]
fn force_never_removes_a_file_tauguard_did_not_write_for_any_command_that_writes_a_folder() {
    let _g = process_lock();
    let dir = fresh_dir("folder-users");
    let rt = dir.join("rt");
    realtime_run(&rt);
    let u = users_folder(&dir.join("user"));
    let us = u.to_str().unwrap();
    let before = snapshot(&u);
    let own_scn = u.join("scenario.toml");
    let own = own_scn.to_str().unwrap();
    let rts = rt.to_str().unwrap();
    let commands: Vec<Vec<&str>> = vec![
        vec!["sim", own, "--duration", "0.01", "--out", us, "--force"],
        vec!["run", "samg1", "--duration", "0.01", "--out", us, "--force"],
        vec![
            "soak",
            "samg1-rt",
            "--duration",
            "1",
            "--out",
            us,
            "--force",
        ],
        vec!["replay", rts, "--out", us, "--force"],
        vec![
            "sweep",
            "samg1",
            "--duration",
            "0.01",
            "--max",
            "0.2",
            "--out",
            us,
            "--force",
        ],
        vec![
            "map",
            "samg1",
            "--x",
            "tau=1e-4..1.2e-4:2",
            "--y",
            "delay=0..0.5:2",
            "--duration",
            "0.01",
            "--out",
            us,
            "--force",
        ],
        vec!["verify", "samg1", "--plot", us, "--grid", "2", "--force"],
        vec!["report", us, "--plot"],
        vec![
            "bench",
            "engine",
            "--reps",
            "1",
            "--no-lockstep",
            "--out",
            us,
        ],
        vec![
            "bench",
            "wakeup",
            "--seconds",
            "0.1",
            "--no-controller",
            "--out",
            us,
        ],
        vec!["bench", "transport", "--out", us],
    ];
    for args in &commands {
        let r = run_tauguard(args, T);
        let t = output_text(&r);
        assert_code(&r, 2);
        // The first entry by name (`link`), or for a command without
        // --force the first three.
        assert!(
            t.contains(&format!("{us} was not written by tauguard")) && t.contains("holds link")
                || t.contains(&format!(
                    "{us} is not empty (5 entries: link, notes.txt, scenario.toml"
                )),
            "{args:?}: {t}"
        );
        assert_eq!(snapshot(&u), before, "{args:?} changed the user's folder");
    }
    // Without --force the same folder is refused as not empty.
    let r = run_tauguard(&["sim", own, "--duration", "0.01", "--out", us], T);
    assert_code(&r, 2);
    assert!(
        output_text(&r).contains("is not empty"),
        "{}",
        output_text(&r)
    );
    assert_eq!(snapshot(&u), before);
}

/// A run folder tauguard wrote, then added to by hand: `--force` names the
/// first foreign entry (a file, a file in tauguard's own sub-folder) and
/// removes nothing, not even tauguard's own files.
#[test]
fn force_refuses_a_run_folder_a_user_added_to_and_removes_nothing() {
    let _g = process_lock();
    let dir = fresh_dir("folder-added");
    let d = dir.join("run");
    let ds = d.to_str().unwrap();
    let sim = |force: bool| {
        let mut a = vec![
            "sim",
            "samg1",
            "--duration",
            "0.02",
            "--no-plot",
            "--out",
            ds,
        ];
        if force {
            a.push("--force");
        }
        run_tauguard(&a, T)
    };
    assert_code(&sim(false), 0);
    std::fs::write(d.join("my-analysis.ipynb"), "{}").unwrap();
    let before = snapshot(&d);
    let r = sim(true);
    assert_code(&r, 2);
    let t = output_text(&r);
    assert!(
        t.contains("my-analysis.ipynb was not written by tauguard")
            && t.contains("removed nothing"),
        "{t}"
    );
    assert_eq!(snapshot(&d), before);
    // A user's file where tauguard would write one (this run drew no
    // plots): a plot is never drawn over it.
    std::fs::remove_file(d.join("my-analysis.ipynb")).unwrap();
    std::fs::write(d.join("x.svg"), "<svg>mine</svg>").unwrap();
    let r = run_tauguard(&["report", ds, "--plot"], T);
    assert!(
        output_text(&r).contains("x.svg not drawn"),
        "{}",
        output_text(&r)
    );
    assert_eq!(
        std::fs::read_to_string(d.join("x.svg")).unwrap(),
        "<svg>mine</svg>"
    );
    let r = sim(true);
    assert_code(&r, 2);
    assert!(
        output_text(&r).contains("x.svg was not written by tauguard"),
        "{}",
        output_text(&r)
    );
    assert_eq!(
        std::fs::read_to_string(d.join("x.svg")).unwrap(),
        "<svg>mine</svg>"
    );
}

/// `--force` on folders tauguard wrote works: a two-process run's folder
/// (the processes' logs, the plant's and controller's records), and a
/// realtime run's with its `report --plot` histograms and a replay in its
/// `replay/` sub-folder are cleared, and the new run succeeds in them.
#[test]
fn force_clears_a_folder_tauguard_wrote_and_the_new_run_succeeds() {
    let _g = process_lock();
    let dir = fresh_dir("folder-clear");
    let d = dir.join("run");
    let ds = d.to_str().unwrap();
    let r = run_tauguard(
        &[
            "run",
            "samg1",
            "--duration",
            "0.05",
            "--out",
            ds,
            "--no-plot",
        ],
        T,
    );
    assert_code(&r, 0);
    for f in [
        "plant.log",
        "controller.csv",
        "controller.json",
        "plant.json",
    ] {
        assert!(d.join(f).exists(), "{f}");
    }
    let r = run_tauguard(
        &[
            "sim",
            "samg1",
            "--duration",
            "0.02",
            "--out",
            ds,
            "--force",
            "--no-plot",
        ],
        T,
    );
    assert_code(&r, 0);
    for f in [
        "plant.log",
        "controller.csv",
        "controller.json",
        "plant.json",
        "processes.json",
    ] {
        assert!(!d.join(f).exists(), "{f} is left from the first run");
    }
    assert!(d.join("summary.json").exists());
    // Realtime, its histograms drawn, replayed into its replay/ folder
    // (rewritten by a second replay), then cleared by a new run.
    let rt = dir.join("rt");
    realtime_run(&rt);
    let rts = rt.to_str().unwrap();
    assert_code(&run_tauguard(&["report", rts, "--plot"], T), 0);
    assert!(rt.join("hold-histogram.svg").exists());
    assert_code(&run_tauguard(&["replay", rts, "--no-plot"], T), 0);
    assert_code(&run_tauguard(&["replay", rts, "--no-plot"], T), 0);
    assert!(rt.join("replay/samples.csv").exists());
    let r = run_tauguard(
        &[
            "run",
            "samg1",
            "--duration",
            "0.02",
            "--out",
            rts,
            "--force",
            "--no-plot",
        ],
        T,
    );
    assert_code(&r, 0);
    assert!(!rt.join("replay").exists() && !rt.join("hold-histogram.svg").exists());
    assert!(
        !rt.join("controller.hlog").exists(),
        "a realtime record beside a lockstep run"
    );
    // The folder of a plant and a controller started by hand.
    rerun_on_run_id(&dir, tauguard::transport::RunId::fresh("byhand").as_str());
    let by_hand = dir.join("rerun");
    assert!(by_hand.join("plant.json").exists() && by_hand.join("controller.csv").exists());
    let r = run_tauguard(
        &[
            "sim",
            "samg1",
            "--duration",
            "0.02",
            "--out",
            by_hand.to_str().unwrap(),
            "--force",
            "--no-plot",
        ],
        T,
    );
    assert_code(&r, 0);
    assert!(!by_hand.join("controller.csv").exists());
    // Sweep, map and verify's folders too.
    for args in [
        vec![
            "sweep",
            "samg1",
            "--duration",
            "0.01",
            "--max",
            "0.2",
            "--out",
        ],
        vec![
            "map",
            "samg1",
            "--x",
            "tau=1e-4..1.2e-4:2",
            "--y",
            "delay=0..0.5:2",
            "--duration",
            "0.01",
            "--out",
        ],
        vec!["verify", "samg1", "--grid", "2", "--plot"],
    ] {
        let f = dir.join(args[0]);
        let mut a = args.clone();
        a.push(f.to_str().unwrap());
        assert_code(&run_tauguard(&a, T), 0);
        a.push("--force");
        assert_code(&run_tauguard(&a, T), 0);
    }
}

/// A run folder of a tauguard from before the marker (or one whose marker
/// was removed) is not known to be tauguard's: `--force` and `report
/// --plot` refuse it whole (exit 2, README), `report` still reads it.
#[test]
fn an_old_run_folder_without_the_marker_is_refused_by_force_and_read_by_report() {
    let _g = process_lock();
    let dir = fresh_dir("folder-old");
    let d = dir.join("run");
    let ds = d.to_str().unwrap();
    assert_code(
        &run_tauguard(&["sim", "samg1", "--duration", "0.02", "--out", ds], T),
        0,
    );
    std::fs::remove_file(d.join(".tauguard-run")).unwrap();
    let before = snapshot(&d);
    let r = run_tauguard(
        &["sim", "samg1", "--duration", "0.02", "--out", ds, "--force"],
        T,
    );
    assert_code(&r, 2);
    assert!(
        output_text(&r).contains("has no .tauguard-run"),
        "{}",
        output_text(&r)
    );
    let r = run_tauguard(&["report", ds, "--plot"], T);
    assert_code(&r, 2);
    assert_eq!(snapshot(&d), before);
    let r = run_tauguard(&["report", ds], T);
    assert_code(&r, 0);
    assert!(output_text(&r).contains("VERDICT"), "{}", output_text(&r));
}

/// Issue 24 item 2: a second command with `--force` on the folder of a live
/// run was exit 0 and left run 1's summary beside run 2's samples. The
/// folder is locked by the command writing it: every other command that
/// would write there is exit 2, and the live run ends with its own records.
#[test]
fn a_folder_a_live_run_writes_is_refused_with_force_and_the_run_keeps_it() {
    let _g = process_lock();
    let dir = fresh_dir("folder-live");
    let d = dir.join("run");
    let ds = d.to_str().unwrap().to_string();
    let mut live = Command::new(tauguard())
        .args([
            "run",
            "samg1-rt",
            "--mode",
            "realtime",
            "--duration",
            "30",
            "--no-plot",
            "--quiet",
            "--out",
            &ds,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    // Live: samples recorded.
    while std::fs::metadata(d.join("samples.csv")).map_or(true, |m| m.len() < 1000) {
        assert!(start.elapsed() < T, "the live run never started");
        std::thread::sleep(Duration::from_millis(50));
    }
    for args in [
        vec!["run", "samg1", "--duration", "0.1", "--out", &ds, "--force"],
        vec!["sim", "samg1", "--duration", "0.1", "--out", &ds, "--force"],
        vec!["report", &ds, "--plot"],
    ] {
        let r = run_tauguard(&args, T);
        assert_code(&r, 2);
        assert!(
            output_text(&r).contains("is in use by a live tauguard command"),
            "{args:?}: {}",
            output_text(&r)
        );
    }
    nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(live.id() as i32),
        nix::sys::signal::Signal::SIGINT,
    )
    .unwrap();
    let st = wait_with_watchdog(&mut live, T, "the live run");
    assert_eq!(st.code(), Some(130));
    let s = json(&d.join("summary.json"));
    assert_eq!(s["mode"], "realtime");
    assert!(s["samples"].as_u64().unwrap() > 0, "{}", s["verdict_line"]);
    let scn = std::fs::read_to_string(d.join("scenario.toml")).unwrap();
    assert!(scn.contains("samg1-rt"), "{scn}");
    // Ended: the folder is free again for --force.
    let r = run_tauguard(
        &[
            "sim",
            "samg1",
            "--duration",
            "0.02",
            "--out",
            &ds,
            "--force",
        ],
        T,
    );
    assert_code(&r, 0);
}

/// Issue 24 item 3: `sweep --out` and `map --out` wrote into non-empty
/// folders and overwrote a previous map without a word. The same rule as
/// `run`: refused without --force, the map byte-identical.
#[test]
fn sweep_and_map_refuse_the_folder_of_a_previous_map_or_sweep_without_force() {
    let _g = process_lock();
    let dir = fresh_dir("folder-map");
    for (args, file) in [
        (
            vec![
                "map",
                "samg1",
                "--x",
                "tau=1e-4..1.2e-4:2",
                "--y",
                "delay=0..0.5:2",
                "--duration",
                "0.01",
                "--out",
            ],
            "map.csv",
        ),
        (
            vec![
                "sweep",
                "samg1",
                "--duration",
                "0.01",
                "--max",
                "0.2",
                "--out",
            ],
            "sweep.json",
        ),
    ] {
        let f = dir.join(args[0]);
        let mut a = args.clone();
        a.push(f.to_str().unwrap());
        assert_code(&run_tauguard(&a, T), 0);
        let first = std::fs::read(f.join(file)).unwrap();
        let mut again = a.clone();
        again[1] = "samg1-rt";
        let r = run_tauguard(&again, T);
        assert_code(&r, 2);
        assert!(
            output_text(&r).contains("is not empty"),
            "{}",
            output_text(&r)
        );
        assert_eq!(
            std::fs::read(f.join(file)).unwrap(),
            first,
            "{file} overwritten"
        );
    }
}

fn mode(p: &Path) -> u32 {
    std::fs::symlink_metadata(p).unwrap().permissions().mode() & 0o7777
}

/// Every entry of `dir` (itself included) has mode `dir_mode` for a folder
/// and `file_mode` for a file.
fn assert_modes(dir: &Path, dir_mode: u32, file_mode: u32) -> usize {
    assert_eq!(mode(dir), dir_mode, "{}", dir.display());
    let mut files = 0;
    for (rel, bytes) in snapshot(dir) {
        let p = dir.join(&rel);
        if bytes == b"dir/" && p.is_dir() {
            assert_eq!(mode(&p), dir_mode, "{}", p.display());
        } else {
            assert_eq!(mode(&p), file_mode, "{} is {:o}", p.display(), mode(&p));
            files += 1;
        }
    }
    files
}

/// Issue 24 item 23: the run folder was 0755 and its files 0644 (another
/// user read a live samples.csv and the pids), while the shared memory is
/// 0600. Folders are 0700 and files 0600, whoever wrote them: the launcher
/// (logs, summary.json), the plant and controller processes (plant.json,
/// controller.json), their recorder threads (samples.csv), the plots;
/// `TAUGUARD_SHARE_RECORDS=1` gives the group 0750 and 0640, and a value
/// that means neither is exit 2. Whatever the umask of the caller.
#[test]
fn records_are_private_by_default_and_shared_with_the_group_on_request() {
    let _g = process_lock();
    let dir = fresh_dir("folder-modes");
    for (env, dm, fm) in [("", 0o700, 0o600), ("1", 0o750, 0o640)] {
        let d = dir.join(format!("run{env}"));
        let r = run_with_env(
            &[
                "run",
                "samg1",
                "--duration",
                "0.05",
                "--out",
                d.to_str().unwrap(),
            ],
            &[("TAUGUARD_SHARE_RECORDS", env)],
        );
        assert_code(&r, 0);
        for f in [
            "plant.log",
            "summary.json",
            "plant.json",
            "controller.json",
            "samples.csv",
            "x.svg",
            ".tauguard-run",
        ] {
            assert!(d.join(f).exists(), "{f}");
        }
        let n = assert_modes(&d, dm, fm);
        assert!(n >= 10, "{n} files");
    }
    let rt = dir.join("rt");
    realtime_run(&rt);
    assert_code(
        &run_tauguard(&["report", rt.to_str().unwrap(), "--plot"], T),
        0,
    );
    assert_code(&run_tauguard(&["replay", rt.to_str().unwrap()], T), 0);
    // timing.csv, the .hlog files, the histograms, replay/.
    assert!(rt.join("plant.hlog").exists() && rt.join("replay/summary.json").exists());
    assert_modes(&rt, 0o700, 0o600);
    let r = run_with_env(
        &[
            "sim",
            "samg1",
            "--duration",
            "0.02",
            "--out",
            dir.join("bad").to_str().unwrap(),
        ],
        &[("TAUGUARD_SHARE_RECORDS", "yes")],
    );
    assert_code(&r, 2);
    assert!(
        output_text(&r).contains("TAUGUARD_SHARE_RECORDS=\"yes\""),
        "{}",
        output_text(&r)
    );
    assert!(!dir.join("bad").exists());
}
