//! Input bounds (issue 24, items 8-14, 18 and 20): every flag and scenario
//! value past its bound is refused with exit 2 naming it, nothing wraps,
//! hangs or allocates what a file merely declares, a program the system
//! cannot execute is bad input, and a full disk is exit 7 naming the file.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::Duration;

use crate::util::*;

/// Every refusal here comes before any run: seconds, not minutes.
const QUICK: Duration = Duration::from_secs(60);

/// `tauguard ARGS` exits 2 and says each of `names`.
fn refused(args: &[&str], names: &[&str]) -> String {
    let out = run_tauguard(args, QUICK);
    assert_code(&out, 2);
    let t = output_text(&out);
    for n in names {
        assert!(t.contains(n), "{args:?}: {n:?} not named:\n{t}");
    }
    t
}

/// Item 9: values whose plant steps or nanoseconds pass 64 bits wrapped in
/// a release build: a stretch of 2e17 tau* ended HELD, a watchdog of 2^57
/// periods engaged 1838 times in 0.5 s, an offset of 1e20 s passed
/// `check`. Each is refused at validation, naming field, value and rule.
#[test]
fn a_time_that_would_overflow_the_run_s_counters_is_refused_naming_the_field() {
    refused(
        &[
            "check",
            "samg1",
            "--set",
            "faults.stretch={ every = 1, by = 2e17 }",
        ],
        &["faults.stretch.by = 200000000000000000", "64 bits"],
    );
    refused(
        &[
            "sim",
            "samg1",
            "--set",
            "faults.stretch={ every = 1, by = 2e17 }",
        ],
        &["faults.stretch.by"],
    );
    refused(
        &[
            "check",
            "samg1",
            "--set",
            "plant.watchdog_periods=144115188075855872",
            "--set",
            "controller.tau=1.28e-4",
        ],
        &["plant.watchdog_periods = 144115188075855872", "64 bits"],
    );
    refused(
        &[
            "check",
            "samg1",
            "--set",
            "plant.actuation={ at = \"deadline\", offset = 1e20 }",
        ],
        &["plant.actuation.offset = 100000000000000000000", "64 bits"],
    );
}

/// Item 9: `sweep --step 1e296 --max 1e300` ran 10000 probes that all
/// "held" (their stretches wrapped); the largest probe is checked first.
#[test]
fn a_sweep_whose_largest_probe_cannot_be_counted_is_refused() {
    refused(
        &["sweep", "samg1", "--step", "1e296", "--max", "1e300"],
        &["--max", "faults.stretch.by"],
    );
    refused(
        &[
            "sweep", "samg1", "--axis", "delay", "--step", "1e296", "--max", "1e300",
        ],
        &["--max", "faults.delay.by"],
    );
}

/// Item 10: `map --threads 18446744073709551615` spawned threads in a
/// loop of 2^64; `verify --grid 100000 --plot` computed past 120 s.
#[test]
fn size_flags_are_bounded_and_refused_at_once() {
    let dir = fresh_dir("bounds-size");
    let out = dir.join("map");
    refused(
        &[
            "map",
            "samg1",
            "--threads",
            "18446744073709551615",
            "--out",
            out.to_str().unwrap(),
        ],
        &["--threads", "this machine's cores"],
    );
    refused(&["map", "samg1", "--threads", "0"], &["--threads"]);
    assert!(!out.exists(), "a refused map wrote {}", out.display());
    let plot = dir.join("region");
    refused(
        &[
            "verify",
            "samg1",
            "--grid",
            "100000",
            "--plot",
            plot.to_str().unwrap(),
        ],
        &["--grid", "2..=80"],
    );
    assert!(
        !plot.exists(),
        "a refused verify drew into {}",
        plot.display()
    );
}

/// Item 20: `verify --period 1e-300`, below one plant step, was taken.
#[test]
fn a_verify_period_below_one_plant_step_is_refused() {
    refused(
        &["verify", "samg1", "--period", "1e-300"],
        &["--period", "plant step"],
    );
    refused(&["verify", "samg1", "--period", "nan"], &["--period"]);
    refused(&["verify", "samg1", "--delay=-1"], &["--delay"]);
}

/// Item 20: `actuation = { at = "arrival", offset = 2e-5 }` ignored the
/// offset; a field that does nothing is refused.
#[test]
fn an_offset_with_arrival_actuation_is_refused_by_check() {
    refused(
        &[
            "check",
            "samg1",
            "--set",
            "plant.actuation={ at = \"arrival\", offset = 2e-5 }",
        ],
        &["plant.actuation.offset", "deadline"],
    );
}

/// Item 14: `check samg1 --duration 100000` (or 1e7) exited 0; a duration
/// flag is at most a day, on every command that takes one.
#[test]
fn a_duration_flag_past_a_day_is_refused_on_every_command() {
    for d in ["100000", "1e7", "inf", "nan", "0"] {
        refused(&["check", "samg1", "--duration", d], &["--duration"]);
    }
    refused(&["sim", "samg1", "--duration", "1e7"], &["--duration"]);
    refused(&["sweep", "samg1", "--duration", "1e7"], &["--duration"]);
    refused(&["map", "samg1", "--duration", "1e7"], &["--duration"]);
    refused(&["soak", "samg1", "--minutes", "1e7"], &["--minutes"]);
    refused(
        &["soak", "samg1", "--sample-seconds", "1e7"],
        &["--sample-seconds"],
    );
    // A day itself is a duration flag's largest value.
    let out = run_tauguard(&["check", "samg1", "--duration", "86400"], QUICK);
    assert_code(&out, 0);
}

/// Item 13: an executable text file without a shebang, as
/// `--plant-command`, `--controller-command` or `[driver] command`, gave
/// "Exec format error (os error 8)", exit 7, and `check` accepted it.
#[test]
fn a_program_the_system_cannot_execute_is_bad_input_for_run_and_check() {
    use std::os::unix::fs::PermissionsExt;
    let dir = fresh_dir("bounds-exec");
    let make = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
        p
    };
    let plain = make("no-shebang", "echo I am a script without a shebang\n");
    let ghost = make("ghost-interpreter", "#!/nonexistent/interpreter\necho hi\n");
    for prog in [&plain, &ghost] {
        let p = prog.to_str().unwrap();
        let out_dir = dir.join(format!(
            "run-{}",
            prog.file_name().unwrap().to_string_lossy()
        ));
        let t = refused(
            &[
                "run",
                "samg1",
                "--plant-command",
                p,
                "--out",
                out_dir.to_str().unwrap(),
            ],
            &["plant side cannot be started", p],
        );
        assert!(!t.contains("os error 8"), "{t}");
        refused(
            &[
                "run",
                "samg1",
                "--controller-command",
                p,
                "--out",
                out_dir.to_str().unwrap(),
            ],
            &["controller side cannot be started", p],
        );
        let scn = scenario_variant(
            &dir,
            "samg1",
            &format!("driver-{}", prog.file_name().unwrap().to_string_lossy()),
            &[(
                "[plant]",
                &format!("[driver]\ncommand = \"{p}\"\n\n[plant]"),
            )],
        );
        refused(&["check", scn.to_str().unwrap()], &[p]);
        refused(
            &[
                "run",
                scn.to_str().unwrap(),
                "--out",
                out_dir.to_str().unwrap(),
            ],
            &["plant side cannot be started", p],
        );
        assert!(
            !out_dir.exists(),
            "a refused run made {}",
            out_dir.display()
        );
    }
    // A script with its #! line is a program.
    let sh = make("with-shebang", "#!/bin/sh\nexit 0\n");
    let scn = scenario_variant(
        &dir,
        "samg1",
        "driver-ok",
        &[(
            "[plant]",
            &format!("[driver]\ncommand = \"{}\"\n\n[plant]", sh.display()),
        )],
    );
    assert_code(&run_tauguard(&["check", scn.to_str().unwrap()], QUICK), 0);
}

/// One short realtime run of samg1-rt, made once for the tests that edit
/// its records (each edits a copy).
fn realtime_run() -> &'static Path {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let _g = process_lock();
        let dir = fresh_dir("bounds-rt").join("run");
        let out = run_tauguard(
            &[
                "run",
                "samg1-rt",
                "--mode",
                "realtime",
                "--duration",
                "0.3",
                "--out",
                dir.to_str().unwrap(),
                "--no-plot",
                "--quiet",
            ],
            Duration::from_secs(120),
        );
        assert!(
            out.status.code().is_some_and(|c| c == 0 || c == 1),
            "the realtime run failed:\n{}",
            output_text(&out)
        );
        dir
    })
}

/// A copy of the realtime run in a fresh folder.
fn copy_of_run(name: &str) -> PathBuf {
    let src = realtime_run();
    let dst = fresh_dir(name).join("run");
    std::fs::create_dir_all(&dst).unwrap();
    for e in std::fs::read_dir(src).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_file() {
            std::fs::copy(e.path(), dst.join(e.file_name())).unwrap();
        }
    }
    dst
}

/// Item 8: with `plant_steps` edited to 1e15 in summary.json, replay
/// simulated 1e15 steps although scenario.toml says 0.3 s. Its length
/// comes from the scenario and the records.
#[test]
fn replay_runs_the_scenario_s_steps_whatever_summary_json_says() {
    let run = copy_of_run("bounds-replay");
    let p = run.join("summary.json");
    let mut s = json(&p);
    let steps = s["plant_steps"].as_u64().expect("plant_steps");
    s["plant_steps"] = serde_json::json!(1_000_000_000_000_000u64);
    std::fs::write(&p, serde_json::to_string_pretty(&s).unwrap()).unwrap();
    let _g = process_lock();
    let out = run_tauguard(
        &["replay", run.to_str().unwrap(), "--no-plot"],
        Duration::from_secs(120),
    );
    let t = output_text(&out);
    assert!(out.status.code().is_some_and(|c| c == 0 || c == 1), "{t}");
    assert!(
        t.contains("plant_steps = 1000000000000000"),
        "no note:\n{t}"
    );
    assert!(
        t.contains(&format!("over {steps} plant steps")),
        "not the run's {steps} steps:\n{t}"
    );
}

/// A V2 + deflate histogram whose inner header declares a payload of
/// 0xFFFFFFFF bytes, base64 (the 341-byte file of the issue).
fn four_gib_histogram() -> String {
    use base64::Engine as _;
    use std::io::Write;
    let mut h = tauguard::histo::NsHistogram::new();
    h.record(138_000);
    let mut v2 = h.encode();
    v2[4..8].copy_from_slice(&u32::MAX.to_be_bytes());
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    z.write_all(&v2).unwrap();
    let deflated = z.finish().unwrap();
    let mut raw = 0x1c84_9314u32.to_be_bytes().to_vec();
    raw.extend((deflated.len() as u32).to_be_bytes());
    raw.extend(deflated);
    base64::engine::general_purpose::STANDARD.encode(raw)
}

/// Item 11: a plant.hlog whose compressed histogram declares a
/// 0xFFFFFFFF-byte payload made `report --plot` zero 4 GiB, and under
/// `ulimit -v 3000000` abort with exit 134. What is read is bounded by what
/// the run could have written: the file is named, the report goes on.
#[test]
fn a_histogram_declaring_a_4_gib_payload_is_refused_without_allocating_it() {
    let run = copy_of_run("bounds-hlog");
    let p = run.join("plant.hlog");
    let text = std::fs::read_to_string(&p).unwrap();
    // Replace the first interval's histogram (the last field of its line).
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let i = lines
        .iter()
        .position(|l| l.starts_with("Tag=") || l.chars().next().is_some_and(|c| c.is_ascii_digit()))
        .expect("an interval line");
    let (head, _) = lines[i].rsplit_once(',').unwrap();
    lines[i] = format!("{head},{}", four_gib_histogram());
    std::fs::write(&p, lines.join("\n") + "\n").unwrap();
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 3000000; exec {} report {} --plot",
            tauguard().display(),
            run.display()
        ))
        .output()
        .unwrap();
    let t = output_text(&out);
    assert_ne!(out.status.code(), Some(134), "aborted:\n{t}");
    assert!(out.status.code().is_some(), "killed by a signal:\n{t}");
    assert!(
        t.contains("plant.hlog") && t.contains("declares a payload of 4294967295 bytes"),
        "the file and its lie not named:\n{t}"
    );
    // The reader itself says the same.
    let e = read_hlog(&p).unwrap_err();
    assert!(e.to_string().contains("declares a payload"), "{e}");
}

/// A tmpfs of one page, filled, for one test; unmounted when dropped.
struct FullDisk(PathBuf);

impl FullDisk {
    fn mount(at: &Path) -> FullDisk {
        std::fs::create_dir_all(at).unwrap();
        let st = Command::new("mount")
            .args([
                "-t",
                "tmpfs",
                "-o",
                "size=12k",
                "tmpfs",
                at.to_str().unwrap(),
            ])
            .status()
            .expect("run mount");
        assert!(st.success(), "mount -t tmpfs failed (root, but no mount?)");
        let disk = FullDisk(at.to_path_buf());
        // Three pages, two of them filled: the one left holds a folder's
        // marker (the folder rule writes it first, tests/run_folder.rs),
        // and the command's first file finds no space.
        std::fs::write(at.join("filler"), vec![0u8; 8 * 1024]).unwrap();
        disk
    }
}

impl Drop for FullDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

/// Every `*.tmp` under `dir`.
fn tmp_files(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .map(|r| {
            r.filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| p.to_string_lossy().ends_with(".tmp"))
                .collect()
        })
        .unwrap_or_default()
}

/// Item 18: `map --out FULL` named the file but exited 2, not 7;
/// `verify --plot FULL` exited 2 naming no file
/// (`BackendError(DrawingError(Os { code: 28 ...`) and left
/// region.svg.tmp. Both are exit 7, the file named, nothing left behind.
#[test]
fn map_and_verify_on_a_full_disk_exit_7_naming_the_file_and_leave_no_tmp() {
    if !nix::unistd::geteuid().is_root() {
        eprintln!("skipped: mounting a tmpfs needs root");
        return;
    }
    let _g = process_lock();
    let dir = fresh_dir("bounds-full");
    let disk = FullDisk::mount(&dir.join("disk"));
    let out = run_tauguard(
        &[
            "map",
            "samg1",
            "--x",
            "tau=1e-4..1.2e-4:2",
            "--y",
            "delay=0..0.1:2",
            "--duration",
            "0.01",
            "--out",
            disk.0.join("map").to_str().unwrap(),
        ],
        Duration::from_secs(120),
    );
    assert_code(&out, 7);
    let t = output_text(&out);
    assert!(
        t.contains("No space left on device") && t.contains("map.csv"),
        "{t}"
    );
    assert!(tmp_files(&disk.0).is_empty(), "{:?}", tmp_files(&disk.0));
    // The map's marker takes the last page: free it for verify's.
    std::fs::remove_dir_all(disk.0.join("map")).unwrap();
    let out = run_tauguard(
        &[
            "verify",
            "samg1",
            "--grid",
            "2",
            "--plot",
            disk.0.join("plot").to_str().unwrap(),
        ],
        Duration::from_secs(120),
    );
    assert_code(&out, 7);
    let t = output_text(&out);
    assert!(
        t.contains("No space left on device") && t.contains("region.svg"),
        "{t}"
    );
    assert!(!t.contains("BackendError"), "{t}");
    assert!(tmp_files(&disk.0).is_empty(), "{:?}", tmp_files(&disk.0));
    drop(disk);
}
