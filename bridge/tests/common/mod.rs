//! Shared helpers of the cross-host tests: the binaries, the machine-wide
//! process lock, two hosts (network namespaces on a veth pair, each with its
//! own iceoryx2 domain) with test certificates made in the test, and one
//! bridged run (two bridges, the plant and the controller, each on its host).

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

pub use tauguard_bridge::netns::{Host, Hosts};

/// The bridge binary cargo built for this test.
pub fn bridge_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_tauguard-bridge"))
}

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The `tauguard` binary (plant, controller, sim), built with the same
/// profile as this test: `cargo test --workspace` builds it anyway; run
/// alone (`cargo test -p tauguard-bridge`) this test builds it first, so it
/// is never missing or stale.
pub fn tauguard() -> PathBuf {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT
        .get_or_init(|| {
            let dir = bridge_bin()
                .parent()
                .expect("the bridge binary has a folder")
                .to_path_buf();
            let profile = if dir.ends_with("release") {
                "release"
            } else {
                "test"
            };
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
            // The whole workspace's test build, as `cargo test --workspace`
            // makes it: the same features, so nothing is built twice (a
            // `-p tauguard-cli` build would unify other features and
            // rebuild the runtime under the running tests).
            let mut c = Command::new(cargo);
            c.args(["build", "--quiet", "--profile", profile])
                .args(["--workspace", "--bins", "--tests"])
                .current_dir(root());
            // Not the variables cargo gives a running test: ring's build
            // script watches CARGO_MANIFEST_DIR, so under them this build
            // rebuilt ring, rustls, quinn, zenoh and the bridge (~2.5 min
            // of every CI run), and the next outer build rebuilt them back.
            for (k, _) in std::env::vars_os() {
                let k = k.to_string_lossy().into_owned();
                if k.starts_with("CARGO_PKG_")
                    || k.starts_with("CARGO_MANIFEST_")
                    || k.starts_with("CARGO_BIN_")
                    || [
                        "CARGO_CRATE_NAME",
                        "CARGO_PRIMARY_PACKAGE",
                        "CARGO_TARGET_TMPDIR",
                        "OUT_DIR",
                    ]
                    .contains(&k.as_str())
                {
                    c.env_remove(&k);
                }
            }
            let st = c.status().expect("run cargo build for the tauguard binary");
            assert!(st.success(), "building the tauguard binary failed: {st}");
            let bin = dir.join("tauguard");
            assert!(bin.exists(), "{} missing after cargo build", bin.display());
            bin
        })
        .clone()
}

/// A shipped scenario file.
pub fn scenario(name: &str) -> PathBuf {
    root().join("scenarios").join(format!("{name}.toml"))
}

/// A fresh folder under `target/test-runs/`.
pub fn fresh_dir(name: &str) -> PathBuf {
    let d = root()
        .join("target")
        .join("test-runs")
        .join(format!("bridge-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create the test folder");
    d
}

/// A copy of a shipped scenario with `key = value` lines replaced.
pub fn scenario_variant(dir: &Path, base: &str, replace: &[(&str, &str)]) -> PathBuf {
    let mut text = std::fs::read_to_string(scenario(base)).expect("read the scenario");
    for (from, to) in replace {
        assert!(text.contains(from), "{base}.toml has no {from:?}");
        text = text.replacen(from, to, 1);
    }
    let p = dir.join(format!("{base}.toml"));
    std::fs::write(&p, text).expect("write the scenario");
    p
}

/// The machine-wide lock of every test that starts processes (the same
/// flock as tests/util.rs): realtime runs never run at once.
pub fn process_lock() -> nix::fcntl::Flock<std::fs::File> {
    let f = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open("/tmp/tauguard-tests.lock")
        .expect("open the test lock file");
    nix::fcntl::Flock::lock(f, nix::fcntl::FlockArg::LockExclusive)
        .unwrap_or_else(|(_, e)| panic!("lock /tmp/tauguard-tests.lock: {e}"))
}

/// Read a JSON file.
pub fn json(path: &Path) -> serde_json::Value {
    let s = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&s).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Run `openssl ARGS` in `dir`.
fn openssl(dir: &Path, args: &[&str]) {
    let out = Command::new("openssl")
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .output()
        .expect("run openssl");
    assert!(
        out.status.success(),
        "openssl {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A CA in `dir/NAME-ca.{pem,key}`.
pub fn make_ca(dir: &Path, name: &str) {
    openssl(
        dir,
        &[
            "req",
            "-x509",
            "-newkey",
            "ec",
            "-pkeyopt",
            "ec_paramgen_curve:prime256v1",
            "-nodes",
            "-keyout",
            &format!("{name}-ca.key"),
            "-out",
            &format!("{name}-ca.pem"),
            "-days",
            "2",
            "-subj",
            &format!("/CN={name} test CA"),
        ],
    );
}

/// A host certificate `dir/NAME.{pem,key}` with common name `cn` and the
/// address `ip`, signed by the CA `ca`, and a bridge configuration
/// `dir/NAME.toml` trusting `trust` (a CA name) that names them.
pub fn make_host_cert(dir: &Path, name: &str, cn: &str, ip: &str, ca: &str, trust: &str) {
    openssl(
        dir,
        &[
            "req",
            "-newkey",
            "ec",
            "-pkeyopt",
            "ec_paramgen_curve:prime256v1",
            "-nodes",
            "-keyout",
            &format!("{name}.key"),
            "-out",
            &format!("{name}.csr"),
            "-subj",
            &format!("/CN={cn}"),
        ],
    );
    std::fs::write(
        dir.join(format!("{name}.ext")),
        format!(
            "subjectAltName=IP:{ip},DNS:{cn}\nextendedKeyUsage=serverAuth,clientAuth\nbasicConstraints=CA:FALSE\n"
        ),
    )
    .expect("write the extensions");
    openssl(
        dir,
        &[
            "x509",
            "-req",
            "-in",
            &format!("{name}.csr"),
            "-CA",
            &format!("{ca}-ca.pem"),
            "-CAkey",
            &format!("{ca}-ca.key"),
            "-CAcreateserial",
            "-out",
            &format!("{name}.pem"),
            "-days",
            "2",
            "-extfile",
            &format!("{name}.ext"),
        ],
    );
    write_config(dir, name, trust, None);
}

/// `dir/NAME.toml`: trust CA `trust`, this host's `NAME.pem`/`NAME.key`,
/// and optionally the peer's common name.
pub fn write_config(dir: &Path, name: &str, trust: &str, peer_name: Option<&str>) {
    let peer = peer_name.map_or(String::new(), |p| format!("peer_name = \"{p}\"\n"));
    std::fs::write(
        dir.join(format!("{name}.toml")),
        format!(
            "[tls]\nca = \"{trust}-ca.pem\"\ncertificate = \"{name}.pem\"\nprivate_key = \"{name}.key\"\n{peer}"
        ),
    )
    .expect("write the bridge configuration");
}

/// The run's certificates: a CA `run`, `plant` and `controller` signed by
/// it (common names `plant`, `controller`), in `dir/certs`.
pub fn run_certificates(dir: &Path, hosts: &Hosts) -> PathBuf {
    let c = dir.join("certs");
    std::fs::create_dir_all(&c).expect("create certs/");
    make_ca(&c, "run");
    make_host_cert(&c, "plant", "plant", &hosts.plant.addr, "run", "run");
    make_host_cert(
        &c,
        "controller",
        "controller",
        &hosts.controller.addr,
        "run",
        "run",
    );
    c
}

/// A process of a run, killed when dropped unless it exited.
pub struct Proc {
    child: Child,
    what: String,
}

impl Proc {
    /// Start `c` with stderr (and stdout) into `log`.
    pub fn spawn(mut c: Command, what: &str, log: &Path) -> Proc {
        let f = std::fs::File::create(log).expect("create the log");
        c.stdin(Stdio::null())
            .stdout(f.try_clone().expect("clone the log"))
            .stderr(f);
        let child = c.spawn().unwrap_or_else(|e| panic!("start {what}: {e}"));
        Proc {
            child,
            what: what.to_string(),
        }
    }

    /// Its pid.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Wait up to `limit`; kill it and panic past that.
    pub fn wait(&mut self, limit: Duration) -> ExitStatus {
        let start = Instant::now();
        loop {
            if let Some(st) = self.child.try_wait().expect("try_wait") {
                return st;
            }
            if start.elapsed() > limit {
                let _ = self.child.kill();
                let _ = self.child.wait();
                panic!("{} did not finish within {limit:?}", self.what);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Kill it now (SIGKILL).
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// How to bridge a run.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// lockstep or realtime.
    pub mode: &'static str,
    /// The scenario file.
    pub scenario: PathBuf,
    /// Extra arguments of the plant's bridge.
    pub plant_bridge: Vec<String>,
    /// Extra arguments of the controller's bridge.
    pub controller_bridge: Vec<String>,
    /// The common name the plant's bridge requires of its peer's
    /// certificate (`tls.peer_name`), if any.
    pub plant_peer_name: Option<String>,
    /// Seconds added to the plant host's CLOCK_MONOTONIC.
    pub plant_clock_offset_s: u64,
}

/// A bridged run in progress: the hosts, its folder, its four processes.
pub struct Run {
    /// The two hosts (removed when the run drops).
    pub hosts: Hosts,
    /// The run folder: `p/` (plant), `c/` (controller), the bridges'
    /// reports and every process's log.
    pub dir: PathBuf,
    /// The certificates.
    pub certs: PathBuf,
    /// The run id.
    pub id: String,
    /// The plant's bridge.
    pub plant_bridge: Proc,
    /// The controller's bridge.
    pub controller_bridge: Proc,
    /// The plant.
    pub plant: Proc,
    /// The controller.
    pub controller: Proc,
}

/// The QUIC endpoint the plant's bridge listens on.
pub fn endpoint(hosts: &Hosts) -> String {
    format!("quic/{}:7447", hosts.plant.addr)
}

/// Start a bridged run: both bridges, then the plant and the controller,
/// each on its host.
pub fn start(name: &str, spec: &RunSpec) -> Run {
    // Built (or found up to date) before anything starts its clock.
    let tauguard = tauguard();
    let dir = fresh_dir(name);
    let hosts = Hosts::create(name, spec.plant_clock_offset_s).unwrap_or_else(|e| {
        panic!(
            "the cross-host tests make two hosts with `ip netns` and a veth pair: \
             they need root and iproute2 (CI runs them as root): {e}"
        )
    });
    let certs = run_certificates(&dir, &hosts);
    if let Some(name) = &spec.plant_peer_name {
        write_config(&certs, "plant", "run", Some(name));
    }
    let id = format!("xh-{name}-{}", std::process::id());
    let bridge = |host: &Host, side: &str, extra: &[String]| {
        let mut c = host.command(bridge_bin());
        c.args(["run", "--side", side, "--run-id", &id])
            .arg("--config")
            .arg(certs.join(format!("{side}.toml")))
            .arg(if side == "plant" {
                "--listen"
            } else {
                "--connect"
            })
            .arg(endpoint(&hosts))
            .arg("--report")
            .arg(dir.join(format!("bridge-{side}.json")))
            // Off the plant's core (0 in the shipped scenarios): the plant
            // spins there at 1 us steps.
            .args(["--core", "1"])
            .args(extra);
        Proc::spawn(
            c,
            &format!("the {side} bridge"),
            &dir.join(format!("bridge-{side}.log")),
        )
    };
    let plant_bridge = bridge(&hosts.plant, "plant", &spec.plant_bridge);
    let controller_bridge = bridge(&hosts.controller, "controller", &spec.controller_bridge);
    let process = |host: &Host, role: &str, out: &str| {
        // The plant stands for a rig's own real-time computer: on this
        // shared VM it spins at 1 us steps beside other work, so it gets
        // the scheduler's highest nice weight (not SCHED_FIFO, which would
        // starve its core's kernel threads). Its stalls are still counted.
        let mut c = if role == "plant" {
            let mut c = host.command("nice");
            c.args(["-n", "-20"]).arg(&tauguard);
            c
        } else {
            host.command(&tauguard)
        };
        c.arg(role)
            .arg("--scenario")
            .arg(&spec.scenario)
            .args(["--run-id", &id, "--mode", spec.mode])
            .arg("--out")
            .arg(dir.join(out));
        Proc::spawn(c, &format!("the {role}"), &dir.join(format!("{role}.log")))
    };
    let plant = process(&hosts.plant, "plant", "p");
    let controller = process(&hosts.controller, "controller", "c");
    Run {
        hosts,
        dir,
        certs,
        id,
        plant_bridge,
        controller_bridge,
        plant,
        controller,
    }
}

/// Exit codes of a finished run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Codes {
    /// The plant.
    pub plant: Option<i32>,
    /// The controller.
    pub controller: Option<i32>,
    /// The plant's bridge.
    pub plant_bridge: Option<i32>,
    /// The controller's bridge.
    pub controller_bridge: Option<i32>,
}

impl Run {
    /// Wait for all four processes (each up to `limit`).
    pub fn wait(&mut self, limit: Duration) -> Codes {
        Codes {
            plant: self.plant.wait(limit).code(),
            controller: self.controller.wait(limit).code(),
            plant_bridge: self.plant_bridge.wait(limit).code(),
            controller_bridge: self.controller_bridge.wait(limit).code(),
        }
    }

    /// Every log of the run, for a failure message.
    pub fn logs(&self) -> String {
        let mut s = String::new();
        for f in ["plant", "controller", "bridge-plant", "bridge-controller"] {
            let p = self.dir.join(format!("{f}.log"));
            let text = std::fs::read_to_string(&p).unwrap_or_default();
            let tail: Vec<&str> = text.lines().rev().take(12).collect();
            s.push_str(&format!("--- {f}.log (last lines)\n"));
            for l in tail.iter().rev() {
                s.push_str(l);
                s.push('\n');
            }
        }
        s
    }
}

/// One `timing.csv` row, the columns the tests read.
#[derive(Debug, Clone)]
pub struct Timing {
    /// Sample index.
    pub k: u64,
    /// applied, superseded, final, watchdog.
    pub status: String,
    /// Step of the sampled state (watchdog: the step it engaged).
    pub state_step: u64,
    /// Step it took effect.
    pub effect_step: u64,
    /// Delay in plant steps.
    pub delay_steps: u64,
    /// Controller publication to plant pick-up, ns (wall clock).
    pub transport_ns: u64,
}

/// Read a plant's `timing.csv`.
pub fn timing(p: &Path) -> Vec<Timing> {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("timing.csv has no {name} column"))
    };
    let (k, st, ss, es, d, tr) = (
        col("k"),
        col("status"),
        col("state_step"),
        col("effect_step"),
        col("delay_steps"),
        col("transport_ns"),
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let n = |i: usize| {
                f[i].parse::<u64>()
                    .unwrap_or_else(|_| panic!("bad row {l}"))
            };
            Timing {
                k: n(k),
                status: f[st].to_string(),
                state_step: n(ss),
                effect_step: n(es),
                delay_steps: n(d),
                transport_ns: n(tr),
            }
        })
        .collect()
}
