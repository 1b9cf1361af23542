//! `tauguard-bridge bench`: one-way latency (round trip / 2) across two
//! network namespaces joined by a veth pair, in the same run: raw Zenoh
//! publish-subscribe over the same mutual-TLS link the bridge uses, the
//! bridge path (a plant-like process on one host's iceoryx2, the two
//! bridges, a controller-like process on the other's), their ratio (goal
//! <= 1.2x at p50), and tauguard's iceoryx2 link on one host as the
//! reference. Needs root (it creates the namespaces) and `openssl` (test
//! certificates, made and removed by the bench).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, ensure, Context, Result};
use serde::{Deserialize, Serialize};
use tauguard::histo::NsHistogram;
use tauguard::transport::{ControlCommand, ControllerLink, PlantLink, PlantState, RunId, Wire};
use zenoh::Wait;

use crate::netns::{Host, Hosts};
use crate::trace::{self, Hop, Trace};

/// `tauguard-bridge bench`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// Recorded round trips per path per round (after a warm-up).
    #[arg(long, default_value_t = 3000)]
    pub round_trips: u64,
    /// Interleaved rounds, each measuring every path once.
    #[arg(long, default_value_t = 3)]
    pub rounds: u32,
    /// The bridges' --poll-us on the bridge path.
    #[arg(long, default_value_t = 20)]
    pub poll_us: u64,
    /// The bridges' --spin-us on the bridge path.
    #[arg(long, default_value_t = 50)]
    pub spin_us: u64,
    /// Write bench.json here (default: bench-out/cross-host-<time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Plain TCP for both the raw Zenoh and the bridge path (default: QUIC, mutual TLS).
    #[arg(long)]
    pub insecure: bool,
    /// Also time every hop of the bridge path (the processes record each
    /// message's passage; hops.txt in the bench folder).
    #[arg(long)]
    pub hops: bool,
}

/// The roles of `tauguard-bridge bench-peer`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PeerKind {
    /// Raw Zenoh: publish pings, time the pongs.
    ZenohPing,
    /// Raw Zenoh: answer each ping.
    ZenohEcho,
    /// iceoryx2: publish plant states, time the commands answering them.
    IoxPing,
    /// iceoryx2: answer each state with a command.
    IoxEcho,
}

/// `tauguard-bridge bench-peer` (internal).
#[derive(Debug, Clone, clap::Args)]
pub struct PeerArgs {
    /// The role.
    #[arg(long, value_enum)]
    pub kind: PeerKind,
    /// Run id (iceoryx2 services) or Zenoh key prefix.
    #[arg(long)]
    pub id: String,
    /// Recorded round trips (ping).
    #[arg(long, default_value_t = 3000)]
    pub round_trips: u64,
    /// Zenoh: configuration file with the certificates.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Zenoh: listen endpoint.
    #[arg(long)]
    pub listen: Vec<String>,
    /// Zenoh: connect endpoint.
    #[arg(long)]
    pub connect: Vec<String>,
    /// Zenoh: plain TCP.
    #[arg(long)]
    pub insecure: bool,
    /// Ping: write the percentiles here (JSON).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Give up after this many seconds whatever happens.
    #[arg(long, default_value_t = 60)]
    pub max_seconds: u64,
    /// iceoryx2 roles: write every message's hop timestamps here.
    #[arg(long)]
    pub trace: Option<PathBuf>,
}

/// One path's one-way latency, ns.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct OneWay {
    /// Recorded round trips.
    pub n: u64,
    /// Median.
    pub p50: u64,
    /// 90th percentile.
    pub p90: u64,
    /// 99th percentile.
    pub p99: u64,
    /// Largest.
    pub max: u64,
}

/// The least warm-up: round trips and time.
const WARMUP: u64 = 300;
const WARMUP_MIN: Duration = Duration::from_millis(300);
/// A reply slower than this fails the segment.
const REPLY: Duration = Duration::from_secs(2);

fn zenoh_session(a: &PeerArgs) -> Result<zenoh::Session> {
    let link = crate::config::load(
        &crate::config::Overrides {
            file: a.config.clone(),
            listen: a.listen.clone(),
            connect: a.connect.clone(),
            insecure: a.insecure,
        },
        10_000,
    )?;
    let json = crate::config::zenoh_json(&link, &a.id);
    let zc = zenoh::Config::from_json5(&json.to_string()).map_err(|e| anyhow::anyhow!("{e}"))?;
    zenoh::open(zc).wait().map_err(|e| anyhow::anyhow!("{e}"))
}

struct Rec {
    h: NsHistogram,
    start: Instant,
    warm: bool,
    want: u64,
}

impl Rec {
    fn new(want: u64) -> Rec {
        Rec {
            h: NsHistogram::new(),
            start: Instant::now(),
            warm: false,
            want,
        }
    }
    fn wants(&self) -> bool {
        !self.warm || self.h.len() < self.want
    }
    fn add(&mut self, i: u64, rtt: Duration) {
        if self.warm {
            self.h.record(rtt.as_nanos() as u64 / 2);
        } else if i >= WARMUP && self.start.elapsed() >= WARMUP_MIN {
            self.warm = true;
        }
    }
    fn one_way(&self) -> OneWay {
        let p = self.h.percentiles();
        OneWay {
            n: self.h.len(),
            p50: p.p50,
            p90: p.p90,
            p99: p.p99,
            max: p.max,
        }
    }
}

fn ping_key(id: &str) -> String {
    format!("tauguard-bench/{id}/ping")
}

fn pong_key(id: &str) -> String {
    format!("tauguard-bench/{id}/pong")
}

/// The peer processes of the bench.
pub fn peer(a: &PeerArgs) -> ExitCode {
    // An orphan never outlives its bench.
    let max = a.max_seconds;
    std::thread::spawn(move || {
        std::thread::sleep(Duration::from_secs(max));
        eprintln!("bench-peer: still running after {max} s: exiting");
        std::process::exit(4);
    });
    tauguard::transport::quiet_logs();
    match peer_inner(a) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bench-peer: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn peer_inner(a: &PeerArgs) -> Result<()> {
    match a.kind {
        PeerKind::ZenohEcho => {
            let s = zenoh_session(a)?;
            let pong = s
                .declare_publisher(pong_key(&a.id))
                .express(true)
                .congestion_control(zenoh::qos::CongestionControl::Block)
                .priority(zenoh::qos::Priority::RealTime)
                .wait()
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            let (tx, rx) = crossbeam_channel::unbounded::<Vec<u8>>();
            let _sub = s
                .declare_subscriber(ping_key(&a.id))
                .callback(move |sample| {
                    let _ = tx.send(sample.payload().to_bytes().into_owned());
                })
                .wait()
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            // Answer from a thread of its own, as the bridge does, polling
            // without sleeping (as the bridge path's processes do): the
            // floor of Zenoh itself, not of a thread's wake-up.
            loop {
                match rx.try_recv() {
                    Ok(b) if b.first() == Some(&0xff) => break,
                    Ok(b) => pong.put(b).wait().map_err(|e| anyhow::anyhow!("{e}"))?,
                    Err(crossbeam_channel::TryRecvError::Empty) => std::thread::yield_now(),
                    Err(_) => break,
                }
            }
            std::thread::sleep(Duration::from_millis(100));
            let _ = s.close().wait();
            Ok(())
        }
        PeerKind::ZenohPing => {
            let s = zenoh_session(a)?;
            let ping = s
                .declare_publisher(ping_key(&a.id))
                .express(true)
                .congestion_control(zenoh::qos::CongestionControl::Block)
                .priority(zenoh::qos::Priority::RealTime)
                .wait()
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            let (tx, rx) = crossbeam_channel::unbounded::<Vec<u8>>();
            let _sub = s
                .declare_subscriber(pong_key(&a.id))
                .callback(move |sample| {
                    let _ = tx.send(sample.payload().to_bytes().into_owned());
                })
                .wait()
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            // The payload of a state envelope: the same bytes as the bridge's.
            let mut payload = vec![0u8; crate::envelope::HEADER + PlantState::SIZE];
            // Wait for the echo to be connected: ping until one comes back.
            let start = Instant::now();
            loop {
                payload[1..9].copy_from_slice(&u64::MAX.to_le_bytes());
                ping.put(payload.clone())
                    .wait()
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
                if rx.recv_timeout(Duration::from_millis(50)).is_ok() {
                    break;
                }
                ensure!(
                    start.elapsed() < Duration::from_secs(20),
                    "the echo never answered"
                );
            }
            while rx.try_recv().is_ok() {}
            let mut rec = Rec::new(a.round_trips);
            let mut i = 0u64;
            while rec.wants() {
                payload[0] = 0;
                payload[1..9].copy_from_slice(&i.to_le_bytes());
                let t0 = Instant::now();
                ping.put(payload.clone())
                    .wait()
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
                loop {
                    match rx.try_recv() {
                        Ok(b) if b.get(1..9) == Some(&i.to_le_bytes()[..]) => break,
                        Ok(_) => {}
                        Err(_) => {
                            ensure!(t0.elapsed() < REPLY, "no pong within 2 s");
                            std::thread::yield_now();
                        }
                    }
                }
                rec.add(i, t0.elapsed());
                i += 1;
            }
            payload[0] = 0xff;
            ping.put(payload)
                .wait()
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            write_one_way(a, &rec.one_way())?;
            std::thread::sleep(Duration::from_millis(100));
            let _ = s.close().wait();
            Ok(())
        }
        PeerKind::IoxPing => {
            let run = RunId::new(&a.id)?;
            let mut trace = Trace::new(a.trace.as_deref());
            let mut link = PlantLink::open_plant(&run)?;
            link.wait_for_peer(Duration::from_secs(30))?;
            let mut rec = Rec::new(a.round_trips);
            let mut st = PlantState::new();
            let mut i = 0u64;
            while rec.wants() {
                st.seq = i;
                st.step = i;
                trace::note(&mut trace, Hop::PingSent, i);
                let t0 = Instant::now();
                link.send(st)?;
                loop {
                    if let Some(c) = link.try_recv()? {
                        if c.k == i {
                            trace::note(&mut trace, Hop::PingRecv, i);
                            break;
                        }
                    }
                    ensure!(t0.elapsed() < REPLY, "no command for state {i} within 2 s");
                    std::thread::yield_now();
                }
                rec.add(i, t0.elapsed());
                i += 1;
            }
            st.flags = tauguard::transport::msg::STATE_FINAL;
            link.send(st)?;
            write_one_way(a, &rec.one_way())?;
            // Give the final state time to cross before the ports go.
            std::thread::sleep(Duration::from_millis(300));
            Ok(())
        }
        PeerKind::IoxEcho => {
            let run = RunId::new(&a.id)?;
            let mut trace = Trace::new(a.trace.as_deref());
            let mut link = ControllerLink::open_controller(&run)?;
            link.wait_for_peer(Duration::from_secs(30))?;
            let tag = tauguard::transport::msg::run_tag(&a.id);
            let mut last = Instant::now();
            loop {
                match link.try_recv()? {
                    Some(s) if s.flags & tauguard::transport::msg::STATE_FINAL != 0 => break,
                    Some(s) => {
                        trace::note(&mut trace, Hop::EchoRecv, s.seq);
                        link.send(ControlCommand::answering(s.seq, 0.0, &s, 0, 0, tag))?;
                        trace::note(&mut trace, Hop::EchoSent, s.seq);
                        last = Instant::now();
                    }
                    None => {
                        ensure!(
                            last.elapsed() < Duration::from_secs(20),
                            "no state for 20 s"
                        );
                        std::thread::yield_now();
                    }
                }
            }
            let mut c = ControlCommand::new();
            c.flags = tauguard::transport::msg::CMD_FINAL;
            link.send(c)?;
            std::thread::sleep(Duration::from_millis(300));
            Ok(())
        }
    }
}

fn write_one_way(a: &PeerArgs, w: &OneWay) -> Result<()> {
    if let Some(p) = &a.out {
        std::fs::write(p, serde_json::to_string(w)?).with_context(|| p.display().to_string())?;
    }
    Ok(())
}

/// Test certificates for the two hosts (openssl; the CA key is removed
/// once they are signed): `ca.pem`, `plant.{pem,key}`, `controller.{pem,key}`
/// in `dir`, and a configuration file per host, `plant.toml` and
/// `controller.toml`. Each certificate names its host's address (the
/// connecting side checks it) and its side as common name.
pub fn make_certificates(dir: &Path, hosts: &Hosts) -> Result<()> {
    std::fs::create_dir_all(dir)?;
    let run = |args: &[&str]| -> Result<()> {
        let out = Command::new("openssl")
            .args(args)
            .current_dir(dir)
            .stdin(Stdio::null())
            .output()
            .context("running openssl (apt-get install openssl)")?;
        ensure!(
            out.status.success(),
            "openssl {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr)
        );
        Ok(())
    };
    let ec = [
        "-newkey",
        "ec",
        "-pkeyopt",
        "ec_paramgen_curve:prime256v1",
        "-nodes",
    ];
    let mut a = vec!["req", "-x509"];
    a.extend(ec);
    a.extend([
        "-keyout",
        "ca.key",
        "-out",
        "ca.pem",
        "-days",
        "2",
        "-subj",
        "/CN=tauguard bench CA",
    ]);
    run(&a)?;
    for (name, h) in [("plant", &hosts.plant), ("controller", &hosts.controller)] {
        let (key, csr, pem, ext) = (
            format!("{name}.key"),
            format!("{name}.csr"),
            format!("{name}.pem"),
            format!("{name}.ext"),
        );
        let subj = format!("/CN={name}");
        let mut a = vec!["req"];
        a.extend(ec);
        a.extend(["-keyout", &key, "-out", &csr, "-subj", &subj]);
        run(&a)?;
        std::fs::write(
            dir.join(&ext),
            format!(
                "subjectAltName=IP:{},DNS:{name}\nextendedKeyUsage=serverAuth,clientAuth\nbasicConstraints=CA:FALSE\n",
                h.addr
            ),
        )?;
        run(&[
            "x509",
            "-req",
            "-in",
            &csr,
            "-CA",
            "ca.pem",
            "-CAkey",
            "ca.key",
            "-CAcreateserial",
            "-out",
            &pem,
            "-days",
            "2",
            "-extfile",
            &ext,
        ])?;
        std::fs::write(
            dir.join(format!("{name}.toml")),
            format!("[tls]\nca = \"ca.pem\"\ncertificate = \"{pem}\"\nprivate_key = \"{key}\"\n"),
        )?;
    }
    let _ = std::fs::remove_file(dir.join("ca.key"));
    Ok(())
}

/// A child process, killed when dropped unless it exited.
struct Proc(Child, &'static str);

impl Proc {
    fn spawn(mut c: Command, what: &'static str) -> Result<Proc> {
        c.stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit());
        Ok(Proc(
            c.spawn().with_context(|| format!("starting {what}"))?,
            what,
        ))
    }
    fn wait(mut self, limit: Duration) -> Result<()> {
        let start = Instant::now();
        loop {
            if let Some(st) = self.0.try_wait()? {
                ensure!(st.success(), "{} ended with {st}", self.1);
                return Ok(());
            }
            if start.elapsed() > limit {
                bail!("{} did not finish within {limit:?}", self.1);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
        }
        let _ = self.0.wait();
    }
}

fn me() -> Result<PathBuf> {
    std::env::current_exe().context("locating tauguard-bridge")
}

struct Setup<'a> {
    hosts: &'a Hosts,
    certs: &'a Path,
    insecure: bool,
    round_trips: u64,
    poll_us: u64,
    spin_us: u64,
    dir: &'a Path,
    hops: bool,
}

impl Setup<'_> {
    fn proto(&self) -> &'static str {
        if self.insecure {
            "tcp"
        } else {
            "quic"
        }
    }

    fn link_args(&self, c: &mut Command, side: &str, listen: bool) {
        let ep = format!("{}/{}:7447", self.proto(), self.hosts.plant.addr);
        c.arg(if listen { "--listen" } else { "--connect" }).arg(ep);
        if self.insecure {
            c.arg("--insecure");
        } else {
            c.arg("--config")
                .arg(self.certs.join(format!("{side}.toml")));
        }
    }

    fn peer(&self, host: &Host, kind: &str, id: &str) -> Result<Command> {
        let mut c = host.command(me()?);
        c.args(["bench-peer", "--kind", kind, "--id", id])
            .args(["--round-trips", &self.round_trips.to_string()]);
        Ok(c)
    }

    fn read(&self, f: &Path) -> Result<OneWay> {
        let s = std::fs::read_to_string(f).with_context(|| f.display().to_string())?;
        Ok(serde_json::from_str(&s)?)
    }

    fn raw_zenoh(&self, round: u32) -> Result<OneWay> {
        let id = format!("raw{round}-{}", std::process::id());
        let f = self.dir.join(format!("{id}.json"));
        let mut e = self.peer(&self.hosts.controller, "zenoh-echo", &id)?;
        self.link_args(&mut e, "controller", false);
        let echo = Proc::spawn(e, "the raw Zenoh echo")?;
        let mut p = self.peer(&self.hosts.plant, "zenoh-ping", &id)?;
        self.link_args(&mut p, "plant", true);
        p.arg("--out").arg(&f);
        Proc::spawn(p, "the raw Zenoh ping")?.wait(Duration::from_secs(60))?;
        echo.wait(Duration::from_secs(5))?;
        self.read(&f)
    }

    fn trace_arg(&self, c: &mut Command, id: &str, who: &str) {
        if self.hops {
            c.arg("--trace")
                .arg(self.dir.join(format!("{id}-{who}.trace")));
        }
    }

    fn bridge(&self, host: &Host, side: &str, id: &str) -> Result<Proc> {
        let mut c = host.command(me()?);
        c.args(["run", "--side", side, "--run-id", id])
            .args([
                "--poll-us",
                &self.poll_us.to_string(),
                "--state-period-us",
                "0",
            ])
            .args(["--spin-us", &self.spin_us.to_string()])
            .args(["--link-timeout", "5"]);
        self.link_args(&mut c, side, side == "plant");
        self.trace_arg(&mut c, id, side);
        Proc::spawn(c, "a bridge")
    }

    fn bridged(&self, round: u32) -> Result<(OneWay, Vec<PathBuf>)> {
        let id = format!("br{round}-{}", std::process::id());
        let f = self.dir.join(format!("{id}.json"));
        let b1 = self.bridge(&self.hosts.plant, "plant", &id)?;
        let b2 = self.bridge(&self.hosts.controller, "controller", &id)?;
        let mut e = self.peer(&self.hosts.controller, "iox-echo", &id)?;
        self.trace_arg(&mut e, &id, "echo");
        let echo = Proc::spawn(e, "the iceoryx2 echo")?;
        let mut p = self.peer(&self.hosts.plant, "iox-ping", &id)?;
        self.trace_arg(&mut p, &id, "ping");
        p.arg("--out").arg(&f);
        Proc::spawn(p, "the iceoryx2 ping")?.wait(Duration::from_secs(60))?;
        echo.wait(Duration::from_secs(10))?;
        b1.wait(Duration::from_secs(10))?;
        b2.wait(Duration::from_secs(10))?;
        let traces = if self.hops {
            ["ping", "plant", "controller", "echo"]
                .iter()
                .map(|w| self.dir.join(format!("{id}-{w}.trace")))
                .collect()
        } else {
            Vec::new()
        };
        Ok((self.read(&f)?, traces))
    }

    fn one_host(&self, round: u32) -> Result<OneWay> {
        let id = format!("iox{round}-{}", std::process::id());
        let f = self.dir.join(format!("{id}.json"));
        let echo = Proc::spawn(
            self.peer(&self.hosts.plant, "iox-echo", &id)?,
            "the iceoryx2 echo",
        )?;
        let mut p = self.peer(&self.hosts.plant, "iox-ping", &id)?;
        p.arg("--out").arg(&f);
        Proc::spawn(p, "the iceoryx2 ping")?.wait(Duration::from_secs(60))?;
        echo.wait(Duration::from_secs(10))?;
        self.read(&f)
    }
}

/// What the bench measured.
#[derive(Debug, Clone, Serialize)]
pub struct BenchResult {
    /// Per round: raw Zenoh, bridge path, iceoryx2 on one host.
    pub rounds: Vec<[OneWay; 3]>,
    /// Per round: bridge p50 / raw Zenoh p50.
    pub ratio_p50: Vec<f64>,
    /// The median of those.
    pub ratio_p50_median: f64,
    /// Whether the median met the goal of 1.2.
    pub goal_met: bool,
}

/// Run the bench.
pub fn run(a: &BenchArgs) -> Result<()> {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("bench-out").join(format!("cross-host-{secs}")));
    std::fs::create_dir_all(&dir)?;
    let hosts = Hosts::create("bench", 0)
        .context("creating two network namespaces (the bench needs root and iproute2)")?;
    let certs = dir.join("certs");
    if !a.insecure {
        make_certificates(&certs, &hosts)?;
    }
    let setup = Setup {
        hosts: &hosts,
        certs: &certs,
        insecure: a.insecure,
        round_trips: a.round_trips,
        poll_us: a.poll_us,
        spin_us: a.spin_us,
        dir: &dir,
        hops: a.hops,
    };
    let mut traces = Vec::new();
    let mut rounds = Vec::new();
    let mut ratios = Vec::new();
    for r in 0..a.rounds {
        let raw = setup.raw_zenoh(r).context("raw Zenoh")?;
        let (br, t) = setup.bridged(r).context("the bridge path")?;
        traces.push(t);
        let iox = setup.one_host(r).context("iceoryx2 on one host")?;
        let ratio = br.p50 as f64 / raw.p50.max(1) as f64;
        eprintln!(
            "round {}: raw zenoh p50 {:.1} us, bridge path p50 {:.1} us ({ratio:.2}x), iceoryx2 one host p50 {:.2} us",
            r + 1,
            raw.p50 as f64 / 1e3,
            br.p50 as f64 / 1e3,
            iox.p50 as f64 / 1e3
        );
        rounds.push([raw, br, iox]);
        ratios.push(ratio);
    }
    let _ = std::fs::remove_dir_all(&certs);
    let mut sorted = ratios.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN);
    let res = BenchResult {
        rounds: rounds.clone(),
        ratio_p50: ratios,
        ratio_p50_median: median,
        goal_met: median <= 1.2,
    };
    tauguard::records::write_json(&dir.join("bench.json"), &res)?;
    print_table(a, &res);
    if a.hops {
        let text = hop_table(&traces)?;
        print!("{text}");
        std::fs::write(dir.join("hops.txt"), text)?;
    }
    println!("bench folder: {}", dir.display());
    Ok(())
}

fn print_table(a: &BenchArgs, r: &BenchResult) {
    let link = if a.insecure {
        "plain TCP"
    } else {
        "QUIC, mutual TLS"
    };
    println!(
        "cross-host transport: veth between two network namespaces, {link}; one-way = round trip / 2; {} round trips x {} rounds; bridges --poll-us {} --spin-us {}",
        a.round_trips, a.rounds, a.poll_us, a.spin_us
    );
    println!(
        "{:<44} {:>9} {:>9} {:>9} {:>9}   p50 ratio",
        "path (median of the rounds)", "p50 us", "p90 us", "p99 us", "max us"
    );
    let med = |i: usize, f: fn(&OneWay) -> u64| {
        let mut v: Vec<u64> = r.rounds.iter().map(|x| f(&x[i])).collect();
        v.sort_unstable();
        v.get(v.len() / 2).copied().unwrap_or(0) as f64 / 1e3
    };
    let rows = [
        ("raw zenoh pub/sub", 0, "1.00 (baseline)".to_string()),
        (
            "bridge path (iceoryx2 > bridge > zenoh > ..)",
            1,
            format!(
                "{:.2}x raw zenoh (goal <= 1.2: {})",
                r.ratio_p50_median,
                if r.goal_met { "met" } else { "NOT met" }
            ),
        ),
        (
            "iceoryx2 on one host (reference)",
            2,
            format!(
                "{:.3}x raw zenoh",
                med(2, |o| o.p50) / med(0, |o| o.p50).max(1e-9)
            ),
        ),
    ];
    for (name, i, ratio) in rows {
        println!(
            "{name:<44} {:>9.2} {:>9.2} {:>9.2} {:>9.2}   {ratio}",
            med(i, |o| o.p50),
            med(i, |o| o.p90),
            med(i, |o| o.p99),
            med(i, |o| o.max),
        );
    }
    let per: Vec<String> = r.ratio_p50.iter().map(|x| format!("{x:.2}")).collect();
    println!("bridge / raw zenoh at p50, per round: {}", per.join(", "));
}

/// Per hop of the bridge path, the time since the previous hop over the
/// recorded round trips of every round (warm-up left out).
fn hop_table(rounds: &[Vec<PathBuf>]) -> Result<String> {
    let mut all: Vec<(Hop, Vec<u64>)> = Vec::new();
    for files in rounds {
        for (i, (hop, d)) in trace::segments(files, WARMUP)?.into_iter().enumerate() {
            match all.get_mut(i) {
                Some((_, v)) => v.extend(d),
                None => all.push((hop, d)),
            }
        }
    }
    let mut s = format!(
        "bridge path, per hop (time since the previous hop, us, all rounds):\n{:<44} {:>8} {:>8} {:>8} {:>8}\n",
        "hop", "n", "p50", "p90", "p99"
    );
    let mut sum50 = 0.0;
    for (hop, mut d) in all {
        d.sort_unstable();
        let q = |p: f64| {
            d.get(((d.len() as f64 * p) as usize).min(d.len().saturating_sub(1)))
                .copied()
                .unwrap_or(0) as f64
                / 1e3
        };
        sum50 += q(0.5);
        s.push_str(&format!(
            "{:<44} {:>8} {:>8.1} {:>8.1} {:>8.1}\n",
            hop.name(),
            d.len(),
            q(0.5),
            q(0.9),
            q(0.99)
        ));
    }
    s.push_str(&format!(
        "sum of the hops' p50: {sum50:.1} us round trip, {:.1} us one-way\n",
        sum50 / 2.0
    ));
    Ok(s)
}
