//! The defects of issue 15, each through the real `tauguard` binary (and
//! the real processes where the claim is about them): flags validated
//! naming the flag, plots that never hang, a stop in every phase, exit codes
//! that tell the truth, a full disk, failed runs that stay readable,
//! nothing accepted silently, messages that name what they are about.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use nix::sys::signal::Signal;
use tauguard::transport::RunId;

use crate::util::*;

const T: Duration = Duration::from_secs(60);

fn lines_without_debug(t: &str) {
    for bad in ["FieldError {", "Some(", "Bfa {", "Err(", "Ok("] {
        assert!(!t.contains(bad), "Rust Debug output {bad:?} in:\n{t}");
    }
}

#[test]
fn every_duration_flag_is_validated_naming_the_flag() {
    let dir = fresh_dir("abuse-durations");
    let out = dir.join("run");
    let o = out.to_str().unwrap();
    for v in ["inf", "1e30", "nan", "-1", "0", "abc"] {
        let flag = format!("--peer-timeout={v}");
        let r = run_tauguard(&["run", "samg1", "--out", o, &flag], T);
        assert_code(&r, 2);
        let t = output_text(&r);
        assert!(t.contains("--peer-timeout"), "{v}: {t}");
        assert!(!t.contains("panicked"), "{v}: {t}");
        // Refused before anything was started.
        assert!(!out.exists(), "{v}: the run folder was made");
    }
    for role in ["plant", "controller"] {
        for (flag, v) in [
            ("--connect-timeout", "nan"),
            ("--connect-timeout", "inf"),
            ("--peer-timeout", "nan"),
        ] {
            let r = run_tauguard(
                &[
                    role,
                    "--scenario",
                    "x.toml",
                    "--run-id",
                    "r",
                    "--out",
                    o,
                    &format!("{flag}={v}"),
                ],
                T,
            );
            assert_code(&r, 2);
            assert!(
                output_text(&r).contains(flag),
                "{role} {flag}={v}: {}",
                output_text(&r)
            );
        }
    }
    for (cmd, flag) in [
        ("soak", "--minutes=-1"),
        ("soak", "--sample-seconds=nan"),
        ("sim", "--duration=0"),
        ("sim", "--duration=inf"),
        ("sweep", "--duration=-3"),
    ] {
        let r = run_tauguard(&[cmd, "samg1", flag, "--out", o], T);
        assert_code(&r, 2);
        let t = output_text(&r);
        assert!(
            t.contains(flag.split('=').next().unwrap()),
            "{cmd} {flag}: {t}"
        );
        lines_without_debug(&t);
    }
}

#[test]
fn sweep_steps_are_validated() {
    for (flag, v) in [
        ("--step", "0"),
        ("--resolution", "0"),
        ("--step", "1e-12"),
        ("--step", "nan"),
        ("--max", "inf"),
    ] {
        let start = Instant::now();
        let r = run_tauguard(
            &[
                "sweep",
                "samg1",
                &format!("{flag}={v}"),
                "--duration",
                "0.01",
            ],
            T,
        );
        assert_code(&r, 2);
        let t = output_text(&r);
        assert!(t.contains(flag) || t.contains("probes"), "{flag}={v}: {t}");
        assert!(start.elapsed() < Duration::from_secs(20), "{flag}={v} ran");
    }
}

#[test]
fn a_huge_eps_is_refused_and_a_plot_that_cannot_be_drawn_is_skipped() {
    let dir = fresh_dir("abuse-eps");
    let scn = scenario_variant(&dir, "samg1", "big", &[("eps = 0.01", "eps = 1e308")]);
    let r = run_tauguard(&["check", scn.to_str().unwrap()], T);
    assert_code(&r, 2);
    let t = output_text(&r);
    assert!(t.contains("controller.eps") && t.contains("tau*"), "{t}");
    // A run whose trajectory reaches a value no axis can draw: the plot is
    // skipped with a warning, the command succeeds, nothing hangs.
    let _g = process_lock();
    let run = dir.join("run");
    let r = run_tauguard(
        &[
            "sim",
            "samg1",
            "--duration",
            "0.05",
            "--out",
            run.to_str().unwrap(),
        ],
        T,
    );
    assert_code(&r, 0);
    let traj = run.join("trajectory.csv");
    let text = std::fs::read_to_string(&traj).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let mut f: Vec<String> = lines[100].split(',').map(str::to_string).collect();
    f[3] = "1e200".into();
    lines[100] = f.join(",");
    std::fs::write(&traj, lines.join("\n") + "\n").unwrap();
    std::fs::remove_file(run.join("x.svg")).unwrap();
    let start = Instant::now();
    let r = run_tauguard(&["report", run.to_str().unwrap(), "--plot"], T);
    assert_code(&r, 0);
    let t = output_text(&r);
    assert!(
        t.contains("WARNING") && t.contains("x.svg not drawn"),
        "{t}"
    );
    assert!(start.elapsed() < Duration::from_secs(30));
    assert!(!run.join("x.svg").exists());
    assert!(run.join("u.svg").exists());
    assert_no_tmp(&run);
}

fn assert_no_tmp(dir: &Path) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        assert!(
            !p.to_string_lossy().ends_with(".tmp"),
            "{} left over",
            p.display()
        );
    }
}

#[test]
fn run_stops_on_sigterm_and_sigint_while_it_gathers() {
    let _g = process_lock();
    let dir = fresh_dir("abuse-gather-stop");
    for sig in [Signal::SIGTERM, Signal::SIGINT] {
        let run = dir.join(format!("run-{sig}"));
        // A test hook holds the launcher after both processes ended, before
        // it gathers: the phase a signal used to be ignored in.
        let mut child = Command::new(tauguard())
            .args([
                "run",
                "samg1",
                "--duration",
                "0.2",
                "--out",
                run.to_str().unwrap(),
                "--no-plot",
            ])
            .env("TAUGUARD_PAUSE_BEFORE_GATHER_MS", "20000")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        wait_until(Duration::from_secs(60), "both processes' reports", || {
            run.join("plant.json").exists() && run.join("controller.json").exists()
        });
        std::thread::sleep(Duration::from_millis(300));
        let t0 = Instant::now();
        signal(child.id() as u64, sig);
        let st = wait_with_watchdog(
            &mut child,
            Duration::from_secs(15),
            &format!("launcher after {sig}"),
        );
        assert_eq!(st.code(), Some(130), "{sig}: {}", stderr_text(&mut child));
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "{sig} took {:?}",
            t0.elapsed()
        );
        assert_no_tmp(&run);
    }
}

#[test]
fn the_first_failure_gives_the_exit_code() {
    let _g = process_lock();
    let dir = fresh_dir("abuse-first");
    // The plant stopped (SIGSTOP): the controller fails first, with 4.
    let scn = scenario_variant(
        &dir,
        "samg1",
        "long",
        &[("duration = 5.0", "duration = 600.0")],
    );
    let run = dir.join("stopped-plant");
    let mut launcher = spawn_tauguard(&[
        "run",
        scn.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
        "--no-plot",
        "--peer-timeout",
        "0.5",
    ]);
    wait_until(Duration::from_secs(30), "samples flowing", || {
        std::fs::metadata(run.join("samples.csv")).is_ok_and(|m| m.len() > 50_000)
            && run.join("processes.json").exists()
    });
    let procs = json(&run.join("processes.json"));
    signal(procs["plant_pid"].as_u64().unwrap(), Signal::SIGSTOP);
    let st = wait_with_watchdog(&mut launcher, Duration::from_secs(30), "launcher");
    let err = stderr_text(&mut launcher);
    assert_eq!(st.code(), Some(4), "{err}");
    assert!(err.contains("first to fail: controller"), "{err}");
    let s = json(&run.join("summary.json"));
    assert_eq!(s["processes"]["first_failure"], "controller");
    // A driver that exits 1 died: exit 3, not "verdict failed".
    let run = dir.join("false-driver");
    let out = run_tauguard(
        &[
            "run",
            "samg1",
            "--out",
            run.to_str().unwrap(),
            "--no-plot",
            "--peer-timeout",
            "0.5",
            "--plant-command",
            "/bin/false",
        ],
        T,
    );
    assert_code(&out, 3);
    let t = output_text(&out);
    assert!(
        t.contains("plant exited with code 1 (not a tauguard exit code: it died, exit 3)"),
        "{t}"
    );
    assert!(!t.contains("verdict failed"), "{t}");
}

#[test]
fn a_peer_that_never_started_never_connected() {
    let _g = process_lock();
    let dir = fresh_dir("abuse-never");
    let scn = scenario_variant(&dir, "samg1", "n", &[]);
    let id = RunId::fresh("never");
    let out = run_tauguard(
        &[
            "controller",
            "--scenario",
            scn.to_str().unwrap(),
            "--run-id",
            id.as_str(),
            "--out",
            dir.join("c").to_str().unwrap(),
            "--connect-timeout",
            "0.3",
        ],
        T,
    );
    assert_code(&out, 4);
    let t = output_text(&out);
    assert!(t.contains("never connected") && !t.contains("hung"), "{t}");
}

/// A 200 KB tmpfs mounted for one test, unmounted when dropped.
struct SmallDisk(PathBuf);

impl SmallDisk {
    fn mount(at: &Path) -> Option<SmallDisk> {
        std::fs::create_dir_all(at).unwrap();
        let st = Command::new("mount")
            .args([
                "-t",
                "tmpfs",
                "-o",
                "size=200k",
                "tmpfs",
                at.to_str().unwrap(),
            ])
            .status()
            .ok()?;
        st.success().then(|| SmallDisk(at.to_path_buf()))
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_is_exit_7_naming_the_file_with_whole_rows_and_no_tmp() {
    if !nix::unistd::geteuid().is_root() {
        eprintln!("skipped: mounting a tmpfs needs root");
        return;
    }
    let _g = process_lock();
    let dir = fresh_dir("abuse-full");
    let Some(disk) = SmallDisk::mount(&dir.join("disk")) else {
        panic!("mount -t tmpfs failed (root, but no mount?)");
    };
    let run = disk.0.join("run");
    let out = run_tauguard(
        &[
            "run",
            "samg1",
            "--duration",
            "1",
            "--out",
            run.to_str().unwrap(),
            "--no-plot",
        ],
        Duration::from_secs(120),
    );
    let t = output_text(&out);
    assert_code(&out, 7);
    assert!(t.contains("No space left on device"), "{t}");
    assert!(
        t.contains(&run.display().to_string()),
        "no file named:\n{t}"
    );
    // The plant's own message, kept by the launcher although plant.log could
    // not hold it.
    assert!(t.contains("plant> "), "the plant's stderr is lost:\n{t}");
    assert_no_tmp(&run);
    assert_csvs_end_at_a_row_boundary(&run);
    // What is on the disk reads as whole rows.
    read_samples(&run.join("samples.csv")).expect("samples.csv reads");
    // sim into the same full disk: 7, the file named, nothing partial.
    let sim_dir = disk.0.join("sim");
    let out = run_tauguard(
        &[
            "sim",
            "samg1",
            "--duration",
            "1",
            "--out",
            sim_dir.to_str().unwrap(),
            "--no-plot",
        ],
        T,
    );
    assert_code(&out, 7);
    let t = output_text(&out);
    assert!(
        t.contains("No space left on device") && t.contains(&sim_dir.display().to_string()),
        "{t}"
    );
    assert_no_tmp(&sim_dir);
    drop(disk);
}

fn kill9(pid: u64) {
    signal(pid, Signal::SIGKILL);
}

fn pid_gone(pid: u64) -> bool {
    // A zombie counts as gone: it runs nothing.
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Err(_) => true,
        Ok(s) => s.split(") ").nth(1).is_some_and(|r| r.starts_with('Z')),
    }
}

#[test]
fn failed_run_folders_stay_readable() {
    let _g = process_lock();
    let dir = fresh_dir("abuse-failed");
    let scn = scenario_variant(
        &dir,
        "samg1",
        "long",
        &[("duration = 5.0", "duration = 600.0")],
    );
    let start_run = |name: &str, mode: &str| {
        let run = dir.join(name);
        let child = spawn_tauguard(&[
            "run",
            scn.to_str().unwrap(),
            "--mode",
            mode,
            "--out",
            run.to_str().unwrap(),
            "--no-plot",
            "--peer-timeout",
            "0.5",
        ]);
        wait_until(Duration::from_secs(30), "samples flowing", || {
            std::fs::metadata(run.join("samples.csv")).is_ok_and(|m| m.len() > 30_000)
                && run.join("processes.json").exists()
        });
        (run.clone(), child, json(&run.join("processes.json")))
    };
    // Lockstep, plant killed.
    let (run, mut l, procs) = start_run("lockstep-plant", "lockstep");
    kill9(procs["plant_pid"].as_u64().unwrap());
    wait_with_watchdog(&mut l, Duration::from_secs(30), "launcher");
    for args in [vec!["report"], vec!["report", "--plot"]] {
        let mut a = args.clone();
        a.push(run.to_str().unwrap());
        let out = run_tauguard(&a, T);
        assert_code(&out, 0);
        assert!(
            output_text(&out).contains("VERDICT"),
            "{}",
            output_text(&out)
        );
    }
    // Realtime, controller killed: report --plot names what is missing; replay runs.
    let (run, mut l, procs) = start_run("realtime-controller", "realtime");
    kill9(procs["controller_pid"].as_u64().unwrap());
    wait_with_watchdog(&mut l, Duration::from_secs(30), "launcher");
    let out = run_tauguard(&["report", run.to_str().unwrap(), "--plot"], T);
    assert_code(&out, 0);
    let t = output_text(&out);
    assert!(
        t.contains("controller.hlog"),
        "the missing file is not named:\n{t}"
    );
    crate::ux::assert_realtime_plots_read_at_a_glance(&run);
    let out = run_tauguard(
        &["replay", run.to_str().unwrap(), "--no-plot"],
        Duration::from_secs(120),
    );
    let t = output_text(&out);
    assert!(!t.contains("mode null") && t.contains("replayed"), "{t}");
    // The launcher killed: its processes stop in order (SIGTERM from the
    // kernel), and the folder is reportable from what they wrote.
    let (run, mut l, procs) = start_run("launcher", "lockstep");
    kill9(l.id() as u64);
    let _ = l.wait();
    for side in ["plant_pid", "controller_pid"] {
        let pid = procs[side].as_u64().unwrap();
        wait_until(
            Duration::from_secs(10),
            &format!("{side} {pid} to stop"),
            || pid_gone(pid),
        );
    }
    wait_until(Duration::from_secs(10), "plant.json", || {
        run.join("plant.json").exists()
    });
    let plant = json(&run.join("plant.json"));
    assert_eq!(plant["interrupted"], true, "{}", plant["ending"]);
    assert!(!run.join("summary.json").exists());
    let out = run_tauguard(&["report", run.to_str().unwrap()], T);
    assert_code(&out, 0);
    let t = output_text(&out);
    assert!(t.contains("plant.json") && t.contains("INTERRUPTED"), "{t}");
    assert_csvs_end_at_a_row_boundary(&run);
}

#[test]
fn edited_records_are_refused_not_read_in_part() {
    let _g = process_lock();
    let dir = fresh_dir("abuse-edited");
    let scn = scenario_variant(&dir, "samg1", "rt", &[("duration = 5.0", "duration = 0.3")]);
    let run = dir.join("run");
    assert_code(&run_mode(&scn, "realtime", &run), 0);
    let copy = |name: &str| {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).unwrap();
        for e in std::fs::read_dir(&run).unwrap() {
            let p = e.unwrap().path();
            if p.is_file() {
                std::fs::copy(&p, d.join(p.file_name().unwrap())).unwrap();
            }
        }
        d
    };
    let edit = |d: &Path, file: &str, line: usize, f: &dyn Fn(&str) -> String| {
        let p = d.join(file);
        let text = std::fs::read_to_string(&p).unwrap();
        let mut v: Vec<String> = text.lines().map(str::to_string).collect();
        v[line - 1] = f(&v[line - 1]);
        std::fs::write(&p, v.join("\n") + "\n").unwrap();
    };
    // The first applied row from line 30 on (a stalled run has watchdog rows).
    let applied = {
        let text = std::fs::read_to_string(run.join("timing.csv")).unwrap();
        text.lines()
            .enumerate()
            .skip(29)
            .find(|(_, l)| l.contains(",applied,"))
            .map(|(i, _)| i + 1)
            .unwrap()
    };
    let extra = copy("extra");
    edit(&extra, "timing.csv", 20, &|l| format!("{l},9"));
    let out = run_tauguard(&["replay", extra.to_str().unwrap(), "--no-plot"], T);
    assert_code(&out, 2);
    let t = output_text(&out);
    assert!(
        t.contains("timing.csv:20") && t.contains("expected 12 fields, found 13"),
        "{t}"
    );
    let status = copy("status");
    edit(&status, "timing.csv", applied, &|l| {
        l.replacen("applied", "lost", 1)
    });
    let out = run_tauguard(&["replay", status.to_str().unwrap(), "--no-plot"], T);
    assert_code(&out, 2);
    assert!(
        output_text(&out).contains("unknown status \"lost\""),
        "{}",
        output_text(&out)
    );
    // samples.csv cut to 10 bytes: report refuses it.
    let cut = copy("cut");
    let p = cut.join("samples.csv");
    let bytes = std::fs::read(&p).unwrap();
    std::fs::write(&p, &bytes[..10]).unwrap();
    let out = run_tauguard(&["report", cut.to_str().unwrap()], T);
    assert_code(&out, 2);
    assert!(
        output_text(&out).contains("samples.csv"),
        "{}",
        output_text(&out)
    );
    // The original replays bit for bit; DIFFERS is exit 1 with no Debug output.
    let out = run_tauguard(
        &["replay", run.to_str().unwrap(), "--no-plot"],
        Duration::from_secs(120),
    );
    assert_code(&out, 0);
    let differs = copy("differs");
    edit(&differs, "samples.csv", 50, &|l| {
        let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
        f[3] = "0.125".into();
        f.join(",")
    });
    let out = run_tauguard(
        &["replay", differs.to_str().unwrap(), "--no-plot"],
        Duration::from_secs(120),
    );
    assert_code(&out, 1);
    let t = output_text(&out);
    assert!(t.contains("DIFFERS       at sample 48"), "{t}");
    lines_without_debug(&t);
}

#[test]
fn tune_refuses_what_a_scenario_refuses() {
    let out = run_tauguard(
        &["tune", "--tau", "1e-4", "--c1", "1e200", "--g2", "1e200"],
        T,
    );
    assert_code(&out, 2);
    let t = output_text(&out);
    assert!(
        t.contains("not a finite number") && !t.contains("eps > inf"),
        "{t}"
    );
    let out = run_tauguard(
        &[
            "tune", "--eps", "0.01", "--tau", "1.38e-4", "--g2", "1.5", "--dbar", "6",
        ],
        T,
    );
    assert_code(&out, 1);
    assert!(output_text(&out).contains("NO admissible c1"));
    let out = run_tauguard(
        &[
            "tune", "--eps", "0.01", "--c1", "5", "--g2", "1.5", "--dbar", "6",
        ],
        T,
    );
    assert_code(&out, 2);
    assert!(
        output_text(&out).contains("Assumption 3"),
        "{}",
        output_text(&out)
    );
    // A negative value after a space is a value, and refused as one.
    let out = run_tauguard(
        &["tune", "--eps", "-0.01", "--tau", "1e-4", "--g2", "1.5"],
        T,
    );
    assert_code(&out, 2);
    let t = output_text(&out);
    assert!(
        t.contains("--eps = -0.01: must be a finite number > 0"),
        "{t}"
    );
}

#[test]
fn realtime_scenarios_that_will_lose_records_or_share_a_core_are_warned_about() {
    let out = run_tauguard(&["check", "samg1", "--set", "controller.tau=1e-6"], T);
    assert_code(&out, 0);
    let t = output_text(&out);
    assert!(
        t.contains("WARNING (realtime runs): controller.tau = 0.000001")
            && t.contains("drops most rows"),
        "{t}"
    );
    let out = run_tauguard(
        &[
            "check",
            "samg1",
            "--set",
            "plant.core=1",
            "--set",
            "controller.core=1",
        ],
        T,
    );
    assert_code(&out, 0);
    assert!(
        output_text(&out).contains("both processes on one core"),
        "{}",
        output_text(&out)
    );
    let out = run_tauguard(&["check", "samg1"], T);
    assert!(
        !output_text(&out).contains("WARNING"),
        "{}",
        output_text(&out)
    );
}

#[test]
fn messages_name_programs_paths_and_values() {
    let dir = fresh_dir("abuse-messages");
    let long = "n".repeat(300);
    let scn = scenario_variant(
        &dir,
        "samg1",
        "long-name",
        &[("name = \"samg1\"", &format!("name = \"{long}\""))],
    );
    let out = run_tauguard(&["check", scn.to_str().unwrap()], T);
    assert_code(&out, 2);
    let t = output_text(&out);
    assert!(
        t.contains("name = \"nnnn") && t.contains("(300 characters)") && t.contains("at most 64"),
        "{t}"
    );
    let scn = scenario_variant(
        &dir,
        "samg1",
        "rho",
        &[("name = \"samg1\"", "name = \"ρ-test\"")],
    );
    let out = run_tauguard(&["check", scn.to_str().unwrap()], T);
    assert_code(&out, 2);
    let t = output_text(&out);
    assert!(
        t.contains("name = \"ρ-test\"") && t.contains("'ρ' (U+03C1)"),
        "{t}"
    );
    // check prints the driver program run would start, and refuses a missing one.
    let out = run_tauguard(
        &[
            "check",
            scenario("dc-motor").to_str().unwrap(),
            "--set",
            "driver.command=/bin/true",
            "--set",
            "driver.args=[\"--gain\", \"two words\"]",
        ],
        T,
    );
    assert_code(&out, 0);
    let t = output_text(&out);
    assert!(
        t.contains("run starts the plant side as: /bin/true --gain 'two words' --scenario"),
        "{t}"
    );
    let out = run_tauguard(
        &[
            "check",
            scenario("dc-motor").to_str().unwrap(),
            "--set",
            "driver.command=/nonexistent/driver",
        ],
        T,
    );
    assert_code(&out, 2);
    assert!(
        output_text(&out).contains("/nonexistent/driver"),
        "{}",
        output_text(&out)
    );
    // The same for a scenario's own controller program (docs/CONTROLLER.md).
    let out = run_tauguard(
        &[
            "check",
            "samg1",
            "--set",
            "controller.command=/bin/true",
            "--set",
            "controller.args=[\"my law.py\"]",
        ],
        T,
    );
    assert_code(&out, 0);
    let t = output_text(&out);
    assert!(
        t.contains("run starts the controller side as: /bin/true 'my law.py' --scenario"),
        "{t}"
    );
    let out = run_tauguard(
        &[
            "check",
            "samg1",
            "--set",
            "controller.command=/nonexistent/controller",
        ],
        T,
    );
    assert_code(&out, 2);
    let t = output_text(&out);
    assert!(
        t.contains("[controller] command") && t.contains("/nonexistent/controller"),
        "{t}"
    );
    let run = dir.join("rc");
    let out = run_tauguard(
        &[
            "run",
            "samg1",
            "--out",
            run.to_str().unwrap(),
            "--controller-command",
            "/nonexistent/controller --gain 2",
        ],
        T,
    );
    assert_code(&out, 2);
    assert!(
        output_text(&out).contains("/nonexistent/controller"),
        "{}",
        output_text(&out)
    );
    assert!(!run.exists());
    // run names a program it cannot start, before starting anything.
    let run = dir.join("r");
    let out = run_tauguard(
        &[
            "run",
            "samg1",
            "--out",
            run.to_str().unwrap(),
            "--plant-command",
            "/nonexistent/plant",
        ],
        T,
    );
    assert_code(&out, 2);
    assert!(
        output_text(&out).contains("/nonexistent/plant"),
        "{}",
        output_text(&out)
    );
    assert!(!run.exists());
    // --out under a file.
    let file = dir.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let bad = file.join("run");
    let out = run_tauguard(&["sim", "samg1", "--out", bad.to_str().unwrap()], T);
    assert_code(&out, 2);
    assert!(
        output_text(&out).contains(&bad.display().to_string()),
        "{}",
        output_text(&out)
    );
    // check shows the law by its name.
    let out = run_tauguard(&["check", "samg1"], T);
    lines_without_debug(&output_text(&out));
    assert!(output_text(&out).contains("law bfa"));
}

#[test]
fn run_names_the_programs_it_starts() {
    let _g = process_lock();
    let dir = fresh_dir("abuse-names");
    let run = dir.join("r");
    let out = run_tauguard(
        &[
            "run",
            "samg1",
            "--duration",
            "0.05",
            "--out",
            run.to_str().unwrap(),
            "--no-plot",
        ],
        T,
    );
    assert_code(&out, 0);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("starting      plant: ")
            && err.contains(" plant")
            && err.contains("controller: "),
        "{err}"
    );
}
