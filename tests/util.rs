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
    run_tauguard_env(args, &[], limit)
}

/// [`run_tauguard`] with `env` set for the process.
pub fn run_tauguard_env(args: &[&str], env: &[(&str, &str)], limit: Duration) -> Output {
    let mut child = Command::new(tauguard())
        .args(args)
        .envs(env.iter().copied())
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

/// A CSV file read as text: its header and its rows (no quoting: tauguard's
/// files have none).
pub struct Csv {
    /// Column names.
    pub header: Vec<String>,
    /// Rows, split on commas.
    pub rows: Vec<Vec<String>>,
}

impl Csv {
    /// Read `path`.
    pub fn read(path: &Path) -> Csv {
        let text =
            std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut lines = text.lines();
        let header = lines
            .next()
            .unwrap_or_else(|| panic!("{}: empty", path.display()))
            .split(',')
            .map(str::to_string)
            .collect();
        let rows = lines
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect();
        Csv { header, rows }
    }

    /// The index of column `name`.
    pub fn col(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", self.header))
    }

    /// Column `name` of `row`, parsed.
    pub fn get<T: std::str::FromStr>(&self, row: &[String], name: &str) -> T
    where
        T::Err: std::fmt::Debug,
    {
        let i = self.col(name);
        row[i]
            .parse()
            .unwrap_or_else(|e| panic!("{name} = {:?}: {e:?}", row[i]))
    }

    /// The rows whose column `name` equals `value`.
    pub fn rows_where<'a>(&'a self, name: &str, value: &str) -> Vec<&'a Vec<String>> {
        let i = self.col(name);
        self.rows.iter().filter(|r| r[i] == value).collect()
    }
}

/// `tauguard ARGS` started in the background, stdout discarded, stderr piped.
pub fn spawn_tauguard(args: &[&str]) -> Child {
    Command::new(tauguard())
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn tauguard")
}

/// All of a child's stderr (after it ended).
pub fn stderr_text(child: &mut Child) -> String {
    let mut s = String::new();
    if let Some(e) = child.stderr.as_mut() {
        let _ = std::io::Read::read_to_string(e, &mut s);
    }
    s
}

/// stdout and stderr of an output, as one text.
pub fn output_text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Send `sig` to process `pid`.
pub fn signal(pid: u64, sig: nix::sys::signal::Signal) {
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid as i32), sig).expect("signal");
}

/// Wait until `cond` holds, polling every 10 ms, up to `limit` (panics past it).
pub fn wait_until(limit: Duration, what: &str, mut cond: impl FnMut() -> bool) {
    let start = Instant::now();
    while !cond() {
        assert!(start.elapsed() < limit, "{what}: not within {limit:?}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The pids of the iceoryx2 nodes registered on this machine, by node
/// directory (`/tmp/iceoryx2/nodes/<id>/iox2_node.details` names the process).
pub fn iceoryx2_nodes() -> Vec<(PathBuf, u32)> {
    let Ok(dir) = std::fs::read_dir("/tmp/iceoryx2/nodes") else {
        return Vec::new();
    };
    dir.filter_map(|e| e.ok())
        .filter(|e| e.path().is_dir())
        .filter_map(|e| {
            let details = std::fs::read_to_string(e.path().join("iox2_node.details")).ok()?;
            let pid = details
                .lines()
                .find_map(|l| l.trim().strip_prefix("process = "))?
                .trim()
                .parse()
                .ok()?;
            Some((e.path(), pid))
        })
        .collect()
}

/// Run one short lockstep samg1 by hand (`tauguard plant` and `tauguard
/// controller`) on an existing run id, plant first, the controller once the
/// plant's node is up (so the plant is the one that finds any stale
/// resources). Both must exit 0; returns the plant's `plant.json`.
pub fn rerun_on_run_id(dir: &Path, run_id: &str) -> serde_json::Value {
    rerun_on_run_id_with(dir, run_id, "")
}

/// [`rerun_on_run_id`] with `extra` appended to the scenario.
pub fn rerun_on_run_id_with(dir: &Path, run_id: &str, extra: &str) -> serde_json::Value {
    let scn = scenario_variant(
        dir,
        "samg1",
        "rerun",
        &[("duration = 5.0", "duration = 0.2")],
    );
    let text = std::fs::read_to_string(&scn).unwrap() + extra;
    std::fs::write(&scn, text).unwrap();
    let out = dir.join("rerun");
    let side = |role: &str| {
        spawn_tauguard(&[
            role,
            "--scenario",
            scn.to_str().unwrap(),
            "--run-id",
            run_id,
            "--out",
            out.to_str().unwrap(),
            "--mode",
            "lockstep",
        ])
    };
    let mut plant = side("plant");
    let pid = plant.id();
    wait_until(Duration::from_secs(10), "the plant's node", || {
        iceoryx2_nodes().iter().any(|(_, p)| *p == pid)
    });
    let mut controller = side("controller");
    let sp = wait_with_watchdog(
        &mut plant,
        Duration::from_secs(60),
        "plant on the reused run id",
    );
    let sc = wait_with_watchdog(
        &mut controller,
        Duration::from_secs(60),
        "controller on the reused run id",
    );
    assert!(
        sp.success() && sc.success(),
        "a run on the reused run id {run_id} failed: plant {sp:?}\n{}\ncontroller {sc:?}\n{}",
        stderr_text(&mut plant),
        stderr_text(&mut controller)
    );
    json(&out.join("plant.json"))
}

/// Every CSV file of a run folder ends at a row boundary (a newline).
pub fn assert_csvs_end_at_a_row_boundary(dir: &Path) {
    for e in std::fs::read_dir(dir).expect("run folder") {
        let p = e.expect("entry").path();
        if p.extension().is_some_and(|x| x == "csv") {
            let bytes = std::fs::read(&p).unwrap();
            assert!(
                bytes.ends_with(b"\n"),
                "{} does not end at a row boundary: ...{:?}",
                p.display(),
                String::from_utf8_lossy(&bytes[bytes.len().saturating_sub(40)..])
            );
        }
    }
}

/// A realtime run's verdict says what its counts say: HELD when no set was
/// left (with the broken premise named when a hold exceeded tau*), else
/// VIOLATED with the cause the excursions were classified with; and
/// excursions.csv holds exactly the excursions counted.
pub fn assert_realtime_verdict_agrees(run: &Path, s: &serde_json::Value) {
    let v = s["verdict_line"].as_str().expect("verdict");
    let kind = s["verdict"]["kind"].as_str().expect("verdict kind");
    let over = s["timing"]["counts"]["over_tau_star"].as_u64().unwrap();
    let delayed = s["timing"]["counts"]["delayed"].as_u64().unwrap();
    let ab = s["excursion_classes"]["assumption_broken"]
        .as_u64()
        .unwrap();
    let me = s["excursion_classes"]["model_error"].as_u64().unwrap();
    let ctl = s["excursion_classes"]["controller"].as_u64().unwrap();
    let left = !s["left_barrier"].is_null()
        || s["left_div34_after_entry"] == true
        || s["left_final_set_after_entry"] == true;
    assert_eq!(
        left,
        ab + me + ctl > 0,
        "excursions {ab}+{me}+{ctl} vs left: {v}"
    );
    let theorem_broken = !s["verdict"]["theorem"].is_null();
    assert_eq!(
        theorem_broken,
        over + delayed > 0,
        "the theorem break agrees with the counts ({over} holds above tau*, {delayed} delayed): {v}"
    );
    let ok = match (left, theorem_broken) {
        (false, false) => kind == "held",
        (false, true) => kind == "held_no_guarantee" || kind == "held_verified",
        (true, _) if ab > 0 && me + ctl == 0 => kind == "violated_assumption_broken",
        (true, _) if me > 0 && ab + ctl == 0 => kind == "violated_model_error",
        (true, _) if ctl > 0 && ab + me == 0 => kind == "violated_controller",
        (true, _) => kind.starts_with("violated"),
    };
    assert!(ok, "verdict {kind} disagrees with the counts: {v}");
    let e = Csv::read(&run.join("excursions.csv"));
    assert_eq!(
        e.rows_where("classification", "assumption_broken").len() as u64,
        ab
    );
    assert_eq!(
        e.rows_where("classification", "model_error").len() as u64,
        me
    );
    assert_eq!(
        e.rows_where("classification", "controller").len() as u64,
        ctl
    );
}

const STALE_COPY: &str = "a stale copy that must survive\n";

/// Before a run writes `names` into `dir`: make each a hard link to a file
/// of its own, so that writing in place (instead of writing a temporary
/// file and renaming it over the name) shows in the other link.
pub fn link_before_writing(dir: &Path, names: &[&str]) {
    std::fs::create_dir_all(dir).unwrap();
    for n in names {
        let keep = dir.join(format!(".keep-{n}"));
        std::fs::write(&keep, STALE_COPY).unwrap();
        std::fs::hard_link(&keep, dir.join(n)).unwrap();
    }
}

/// After the run: each of `names` is a new file renamed into place (the
/// linked copy untouched), and no temporary file is left over.
pub fn assert_renamed_into_place(dir: &Path, names: &[&str]) {
    use std::os::unix::fs::MetadataExt;
    for n in names {
        let keep = dir.join(format!(".keep-{n}"));
        let file = dir.join(n);
        assert_eq!(
            std::fs::read_to_string(&keep).unwrap(),
            STALE_COPY,
            "{n} was written in place, not renamed into place"
        );
        let (a, b) = (
            std::fs::metadata(&keep).unwrap(),
            std::fs::metadata(&file).unwrap(),
        );
        assert_ne!(a.ino(), b.ino(), "{n} is still the old file");
        assert!(b.len() > 0, "{n} is empty");
    }
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        assert!(
            !p.to_string_lossy().ends_with(".tmp"),
            "{} left over",
            p.display()
        );
    }
}

/// The watchdog's records of a realtime run, checked against each other:
/// every engagement is a `watchdog` row of timing.csv exactly
/// `periods x tau/h` steps after the command before it took effect, and
/// `steps_in_safe_state` is the sum of the safe intervals those rows and the
/// next commands delimit. Returns the engagement steps.
pub fn watchdog_rows_agree(run: &Path, s: &serde_json::Value, periods: u64) -> Vec<u64> {
    let spp = 138;
    let dog = &s["watchdog"];
    assert_eq!(dog["periods"].as_u64(), Some(periods), "{dog}");
    for r in s["plant"]["recorders"].as_array().unwrap() {
        assert_eq!(r[1]["dropped"], 0, "timing rows must all be there: {r}");
    }
    let t = Csv::read(&run.join("timing.csv"));
    let engaged: Vec<u64> = t
        .rows_where("status", "watchdog")
        .into_iter()
        .map(|r| t.get(r, "effect_step"))
        .collect();
    assert_eq!(dog["engaged"].as_u64(), Some(engaged.len() as u64), "{dog}");
    let mut effects: Vec<u64> = t
        .rows
        .iter()
        .filter(|r| r[t.col("status")] == "applied" || r[t.col("status")] == "final")
        .map(|r| t.get(r, "effect_step"))
        .collect();
    effects.sort_unstable();
    let end = s["plant_steps"].as_u64().unwrap();
    let (mut in_safe, mut resumed) = (0u64, 0u64);
    for &w in &engaged {
        let before = effects
            .iter()
            .copied()
            .filter(|&e| e < w)
            .max()
            .unwrap_or(0);
        assert_eq!(
            w - before,
            periods * spp,
            "the watchdog engaged at step {w}, {} steps after the last command took effect at {before}",
            w - before
        );
        match effects.iter().copied().find(|&e| e >= w) {
            Some(back) => {
                in_safe += back - w;
                resumed += 1;
            }
            None => in_safe += end - w,
        }
    }
    assert_eq!(dog["steps_in_safe_state"].as_u64(), Some(in_safe), "{dog}");
    assert_eq!(dog["resumed"].as_u64(), Some(resumed), "{dog}");
    assert_eq!(
        dog["first_engaged_step"].as_u64(),
        engaged.iter().copied().min(),
        "{dog}"
    );
    engaged
}

/// A run's `samples.csv`, through the library's reader (the one place the
/// tests name it).
pub fn read_samples(path: &Path) -> std::io::Result<Vec<tauguard::rows::SampleRecord>> {
    tauguard::rows::read_samples(path)
}

/// A run's `trajectory.csv`, through the library's reader.
pub fn read_trajectory(path: &Path) -> std::io::Result<Vec<tauguard::rows::TrajectoryPoint>> {
    tauguard::rows::read_trajectory(path)
}

/// The tagged histograms of a `.hlog` file, through the library's reader.
pub fn read_hlog(path: &Path) -> std::io::Result<Vec<(String, tauguard::histo::NsHistogram)>> {
    tauguard::histo::read_interval_log(path)
}

/// The lock of venv `target/<name>` (test binaries run at once), held
/// while the guard lives.
fn venv_lock(name: &str) -> nix::fcntl::Flock<std::fs::File> {
    std::fs::create_dir_all(root().join("target")).unwrap();
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(root().join("target").join(format!("{name}.lock")))
        .unwrap();
    nix::fcntl::Flock::lock(lock, nix::fcntl::FlockArg::LockExclusive)
        .unwrap_or_else(|(_, e)| panic!("venv lock: {e}"))
}

/// A Python with `package` (a PyPI requirement, pinned) in a venv
/// `target/<name>`, made on first use (under a lock, as test binaries run
/// at once) and kept; `import` must import once it is there. A machine
/// without python3 fails the tests that need it, it does not skip them.
pub fn python_venv(name: &str, package: &str, import: &str) -> PathBuf {
    let venv = root().join("target").join(name);
    let python = venv.join("bin").join("python3");
    let _lock = venv_lock(name);
    let ready = || {
        Command::new(&python)
            .args(["-c", &format!("import {import}")])
            .status()
            .is_ok_and(|s| s.success())
    };
    if !ready() {
        let _ = std::fs::remove_dir_all(&venv);
        let st = Command::new("python3")
            .args(["-m", "venv", venv.to_str().unwrap()])
            .status()
            .expect("python3 (with venv) is needed");
        assert!(st.success(), "python3 -m venv failed");
        let out = Command::new(&python)
            .args(["-m", "pip", "install", "--quiet", package])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "pip install {package} failed:\n{}",
            output_text(&out)
        );
        assert!(ready(), "{import} does not import after pip install");
    }
    python
}

/// A digest of the package source in `python/` (pyproject.toml and the
/// files of `tauguard_wire/`, by name), to tell an installed copy that is
/// stale.
fn python_wire_digest() -> String {
    use std::hash::{Hash, Hasher};
    let src = root().join("python");
    let mut files = vec![src.join("pyproject.toml")];
    let mut pkg: Vec<PathBuf> = std::fs::read_dir(src.join("tauguard_wire"))
        .expect("python/tauguard_wire")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "py"))
        .collect();
    pkg.sort();
    files.extend(pkg);
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for f in &files {
        f.file_name().hash(&mut h);
        std::fs::read(f).unwrap().hash(&mut h);
    }
    format!("{:016x}", h.finish())
}

/// A Python with iceoryx2's own bindings, the version of the Rust crate,
/// and the repository's `tauguard_wire` installed the way README tells a
/// user to, `pip install ./python`: reinstalled when python/'s source
/// differs from what was installed (its digest is kept in the venv), so
/// the tests never run a stale copy of the wire.
pub fn python_iceoryx2() -> PathBuf {
    let name = "py-iceoryx2";
    let python = python_venv(name, "iceoryx2==0.10.0", "iceoryx2");
    let _lock = venv_lock(name);
    let stamp = root()
        .join("target")
        .join(name)
        .join("tauguard-wire.digest");
    let digest = python_wire_digest();
    if std::fs::read_to_string(&stamp).ok().as_deref() != Some(digest.as_str()) {
        let out = Command::new(&python)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--force-reinstall",
                "--no-deps",
            ])
            .arg(root().join("python"))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "pip install ./python failed:\n{}",
            output_text(&out)
        );
        std::fs::write(&stamp, &digest).unwrap();
    }
    python
}
/// A Python with HdrHistogram_py (PyPI `hdrhistogram`): reads `.hlog`
/// files independently of tauguard.
pub fn python_hdrhistogram() -> PathBuf {
    python_venv("py-hdrhistogram", "hdrhistogram==0.10.8", "hdrh.log")
}
