//! `tauguard bench transport`: one-way latency (round trip / 2) of the plant state
//! between two processes over tauguard's link, raw iceoryx2, a Unix socket, UDP and pipes.

use std::ffi::OsString;
use std::fs::File;
use std::io::{Read, Write};
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsFd;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::atomic::{AtomicU64, AtomicU8, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime};

use crate::baseline::{RawLink, RawPayload, RawRole, RAW_BYTES, RAW_FINAL};
use crate::board::reqres::{RrClient, RrServer};
use crate::board::{BoardPayload, RawBoard, RawPayload16, RawWords};
use crate::floor::{FloorPage, FloorRole};
use anyhow::{anyhow, bail, ensure, Context, Result};
use serde_json::json;
use tauguard::histo::{write_interval_log, NsHistogram, Percentiles};
use tauguard::timing::{available_cores, pin_to_core};
use tauguard::transport::msg::STATE_FINAL;
use tauguard::transport::{
    cleanup_dead_nodes, quiet_logs, ChannelError, ControlCommand, ControllerLink, PlantLink,
    PlantState, RunId, StateLink,
};

/// `tauguard bench transport`.
#[derive(Debug, clap::Args)]
pub struct BenchTransportArgs {
    /// Recorded round trips per transport per round (each after a warm-up).
    #[arg(long, default_value_t = 20_000)]
    pub round_trips: u64,
    /// Interleaved rounds; each runs every transport once, in a rotated order.
    #[arg(long, default_value_t = 5)]
    pub rounds: u32,
    /// Bench folder (default: bench-out/transport-<time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Core of the timing side (this process).
    #[arg(long, default_value_t = 0)]
    pub core_ping: usize,
    /// Core of the echoing side (the peer process).
    #[arg(long, default_value_t = 1)]
    pub core_pong: usize,
    /// Only these transports, comma separated (default: all of them).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub only: Option<Vec<PeerKind>>,
}

/// `tauguard bench transport-peer` (internal): the echoing side of one
/// transport, started by `tauguard bench transport`.
#[derive(Debug, clap::Args)]
pub struct TransportPeerArgs {
    /// The transport to echo on.
    #[arg(long, value_enum)]
    pub kind: PeerKind,
    /// iox, raw: the run id the services are named after.
    #[arg(long)]
    pub id: Option<String>,
    /// uds: the socket path to connect to; floor: the page to map.
    #[arg(long)]
    pub path: Option<PathBuf>,
    /// udp: the address of the timing side's socket.
    #[arg(long)]
    pub addr: Option<SocketAddr>,
    /// Core to pin to.
    #[arg(long, default_value_t = 1)]
    pub core: usize,
    /// Exit (code 4) after this many seconds whatever happens, so an orphan
    /// never outlives a bench that died.
    #[arg(long, default_value_t = 120)]
    pub max_seconds: u64,
}

/// The transports, in table order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PeerKind {
    /// The physical floor: one cache line ping-ponged through a shared page.
    Floor,
    /// tauguard's own link (PlantLink / ControllerLink over iceoryx2).
    Iox,
    /// tauguard's own link with the state on a blackboard (`[link] state =
    /// "blackboard"`).
    IoxBoard,
    /// Raw iceoryx2 publish-subscribe, same payload size.
    Raw,
    /// Raw iceoryx2 blackboard, the plant state's payload.
    Board,
    /// Raw iceoryx2 blackboard, the plant state's payload's cell at a cache line's start.
    BoardLine,
    /// Raw iceoryx2 blackboard, the plant state's payload's counter alone at a line's end.
    BoardApart,
    /// Raw iceoryx2 blackboard, the plant state's payload, the next write cell
    /// taken while waiting.
    BoardWarm,
    /// Raw iceoryx2 blackboard, a 40-byte payload (its cell takes two lines).
    Board40,
    /// Raw iceoryx2 blackboard, a 16-byte payload (its cell fits one line).
    Board16,
    /// Raw iceoryx2 request-response, same payload size.
    Reqres,
    /// Unix domain stream socket.
    Uds,
    /// UDP on 127.0.0.1.
    Udp,
    /// Two pipes (the peer's stdin and stdout).
    Pipe,
}

/// Every transport, in table order.
pub const KINDS: [PeerKind; 14] = [
    PeerKind::Floor,
    PeerKind::Iox,
    PeerKind::IoxBoard,
    PeerKind::Raw,
    PeerKind::Board,
    PeerKind::BoardLine,
    PeerKind::BoardApart,
    PeerKind::BoardWarm,
    PeerKind::Board40,
    PeerKind::Board16,
    PeerKind::Reqres,
    PeerKind::Uds,
    PeerKind::Udp,
    PeerKind::Pipe,
];

impl PeerKind {
    /// The row's name in the printed table.
    pub fn label(self) -> &'static str {
        match self {
            PeerKind::Floor => "floor (cache line)",
            PeerKind::Iox => "tauguard link",
            PeerKind::IoxBoard => "tauguard, state bb",
            PeerKind::Raw => "raw pub/sub",
            PeerKind::Board => "raw blackboard",
            PeerKind::BoardLine => "raw bb, line start",
            PeerKind::BoardApart => "raw bb, counter apart",
            PeerKind::BoardWarm => "raw bb, warmed",
            PeerKind::Board40 => "raw bb, 40 B value",
            PeerKind::Board16 => "raw bb, 16 B value",
            PeerKind::Reqres => "raw request-resp.",
            PeerKind::Uds => "unix socket",
            PeerKind::Udp => "udp loopback",
            PeerKind::Pipe => "pipe pair",
        }
    }

    /// The hlog tag and JSON key (no whitespace: hlog tags forbid it).
    pub fn tag(self) -> &'static str {
        match self {
            PeerKind::Floor => "floor",
            PeerKind::Iox => "tauguard",
            PeerKind::IoxBoard => "tauguard_board",
            PeerKind::Raw => "raw_iceoryx2",
            PeerKind::Board => "raw_blackboard",
            PeerKind::BoardLine => "raw_blackboard_line",
            PeerKind::BoardApart => "raw_blackboard_apart",
            PeerKind::BoardWarm => "raw_blackboard_warm",
            PeerKind::Board40 => "raw_blackboard_40",
            PeerKind::Board16 => "raw_blackboard_16",
            PeerKind::Reqres => "raw_request_response",
            PeerKind::Uds => "unix_socket",
            PeerKind::Udp => "udp",
            PeerKind::Pipe => "pipe",
        }
    }

    /// Blackboard kinds: the bytes of padding entry placed before the one
    /// measured (it starts 16 bytes into a line where iceoryx2 puts it).
    fn pad(self) -> usize {
        match self {
            PeerKind::BoardLine => 48,
            PeerKind::BoardApart => 32,
            _ => 0,
        }
    }

    /// Blackboard kinds: whether each side warms its next write cell.
    fn warm(self) -> bool {
        self == PeerKind::BoardWarm
    }

    fn arg(self) -> &'static str {
        match self {
            PeerKind::Floor => "floor",
            PeerKind::Iox => "iox",
            PeerKind::IoxBoard => "iox-board",
            PeerKind::Raw => "raw",
            PeerKind::Board => "board",
            PeerKind::BoardLine => "board-line",
            PeerKind::BoardApart => "board-apart",
            PeerKind::BoardWarm => "board-warm",
            PeerKind::Board40 => "board40",
            PeerKind::Board16 => "board16",
            PeerKind::Reqres => "reqres",
            PeerKind::Uds => "uds",
            PeerKind::Udp => "udp",
            PeerKind::Pipe => "pipe",
        }
    }
}

/// How long the peer may take to start and connect.
const CONNECT: Duration = Duration::from_secs(10);
/// How long one round trip may take before the peer counts as hung.
const REPLY: Duration = Duration::from_secs(2);
/// A reply slower than this makes the busy-polling side look at whether
/// the peer process still lives (a waitpid per few hundred us, never on
/// the fast path).
const LIVENESS_AFTER: Duration = Duration::from_millis(20);
/// How long the peer waits for the next ping before giving up.
const PEER_IDLE: Duration = Duration::from_secs(5);
/// The least warm-up of a segment (see [`Recorder`]).
const WARMUP_MIN: Duration = Duration::from_millis(200);
/// How long a peer may take to exit once told to.
const EXIT: Duration = Duration::from_secs(5);

/// One segment's parameters.
pub(crate) struct Seg {
    pub(crate) warmup: u64,
    pub(crate) round_trips: u64,
    pub(crate) core_pong: usize,
    /// Past this the watchdog kills the peer, whatever it is doing.
    pub(crate) budget: Duration,
    /// Record whole round trips instead of one-way times (round trip / 2).
    pub(crate) whole_round_trips: bool,
}

/// [`Peer::killed`]: why the watchdog killed the peer.
const KILLED_OVER_BUDGET: u8 = 1;
const KILLED_STALLED: u8 = 2;

/// How often the watchdog of a pipe segment looks at its progress.
const STALL_TICK: Duration = Duration::from_millis(250);

/// The peer process of one segment, killed when dropped before it exited.
struct Peer {
    child: Arc<Mutex<Child>>,
    /// 0, or why the watchdog killed the peer.
    killed: Arc<AtomicU8>,
    /// Round trips done; a pipe segment's watchdog kills the peer when it
    /// stops moving, since a blocking pipe read has no timeout of its own.
    progress: Arc<AtomicU64>,
    budget: Duration,
    stop: Option<mpsc::Sender<()>>,
    dog: Option<JoinHandle<()>>,
}

impl Peer {
    fn spawn(
        kind: PeerKind,
        extra: &[OsString],
        seg: &Seg,
        piped: bool,
    ) -> Result<(Peer, Option<(ChildStdin, ChildStdout)>)> {
        let exe = std::env::current_exe().context("locating the tauguard executable")?;
        let max_seconds = seg.budget.as_secs() + 5;
        let mut cmd = Command::new(exe);
        cmd.args(["bench", "transport-peer", "--kind", kind.arg()])
            .args(["--core", &seg.core_pong.to_string()])
            .args(["--max-seconds", &max_seconds.to_string()])
            .args(extra)
            .stderr(Stdio::inherit());
        if piped {
            cmd.stdin(Stdio::piped()).stdout(Stdio::piped());
        } else {
            cmd.stdin(Stdio::null()).stdout(Stdio::null());
        }
        let mut child = cmd.spawn().context("starting the peer process")?;
        let pipes = if piped {
            let i = child.stdin.take().context("peer stdin")?;
            let o = child.stdout.take().context("peer stdout")?;
            Some((i, o))
        } else {
            None
        };
        let child = Arc::new(Mutex::new(child));
        let killed = Arc::new(AtomicU8::new(0));
        let progress = Arc::new(AtomicU64::new(0));
        let (stop, rx) = mpsc::channel::<()>();
        let dog = {
            let (child, killed, progress) = (child.clone(), killed.clone(), progress.clone());
            let budget = seg.budget;
            // Only a pipe segment needs the ticks; the others sleep through
            // (the wake-ups would land on the pinned ping core).
            let tick = if piped { STALL_TICK } else { budget };
            std::thread::spawn(move || {
                let start = Instant::now();
                let (mut seen, mut moved) = (0, Instant::now());
                while let Err(mpsc::RecvTimeoutError::Timeout) = rx.recv_timeout(tick) {
                    let p = progress.load(Ordering::Relaxed);
                    if p != seen {
                        (seen, moved) = (p, Instant::now());
                    }
                    // Starting the peer may take longer than one reply.
                    let stall = if seen == 0 { CONNECT } else { REPLY };
                    let why = if start.elapsed() >= budget {
                        KILLED_OVER_BUDGET
                    } else if piped && moved.elapsed() > stall {
                        KILLED_STALLED
                    } else {
                        continue;
                    };
                    killed.store(why, Ordering::Relaxed);
                    if let Ok(mut c) = child.lock() {
                        let _ = c.kill();
                    }
                    return;
                }
            })
        };
        let peer = Peer {
            child,
            killed,
            progress,
            budget: seg.budget,
            stop: Some(stop),
            dog: Some(dog),
        };
        Ok((peer, pipes))
    }

    fn exited(&self) -> Option<std::process::ExitStatus> {
        self.child.lock().ok()?.try_wait().ok().flatten()
    }

    /// `Err` when the peer process is gone.
    fn check_alive(&self) -> Result<()> {
        match self.exited() {
            None => Ok(()),
            Some(st) => Err(self.why(st)),
        }
    }

    fn why(&self, st: std::process::ExitStatus) -> anyhow::Error {
        match self.killed.load(Ordering::Relaxed) {
            KILLED_OVER_BUDGET => {
                anyhow!("the peer was still running after {:?}: killed", self.budget)
            }
            KILLED_STALLED => {
                anyhow!("no reply within {REPLY:?} (peer alive but silent: hung?): killed it")
            }
            _ => anyhow!("the peer process ended early ({st})"),
        }
    }

    /// Turn a transport failure into an error that says whether the peer
    /// died.
    fn fail(&self, what: &str, e: impl std::fmt::Display) -> anyhow::Error {
        // Give a peer that is going down a moment to be seen as such.
        std::thread::sleep(Duration::from_millis(50));
        match self.exited() {
            Some(st) => self.why(st).context(format!("{what}: {e}")),
            None => anyhow!("{what}: {e}"),
        }
    }

    /// [`Peer::fail`] for i/o, naming a timeout for what it means.
    fn fail_io(&self, what: &str, e: std::io::Error) -> anyhow::Error {
        if is_timeout(&e) && self.exited().is_none() {
            anyhow!("{what}: no reply within {REPLY:?} (peer alive but silent: hung?)")
        } else {
            self.fail(what, e)
        }
    }

    /// Wait for the peer (already told to stop) to exit successfully.
    fn finish(mut self) -> Result<()> {
        let start = Instant::now();
        loop {
            if let Some(st) = self.exited() {
                self.disarm();
                ensure!(
                    st.success() && self.killed.load(Ordering::Relaxed) == 0,
                    self.why(st)
                );
                return Ok(());
            }
            if start.elapsed() > EXIT {
                bail!("the peer did not exit within {EXIT:?} of the last round trip");
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    fn disarm(&mut self) {
        // Dropping the sender wakes the watchdog, which then returns.
        self.stop.take();
        if let Some(d) = self.dog.take() {
            let _ = d.join();
        }
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        self.disarm();
        if let Ok(mut c) = self.child.lock() {
            if let Ok(None) = c.try_wait() {
                let _ = c.kill();
            }
            let _ = c.wait();
        }
    }
}

/// Busy-poll `poll` for a reply to the ping sent at `t0`, looking at the
/// peer's liveness only once the reply is late.
#[inline]
fn spin<T>(
    peer: &Peer,
    t0: Instant,
    mut poll: impl FnMut() -> Result<Option<T>, ChannelError>,
) -> Result<T> {
    let mut polls = 0u32;
    loop {
        if let Some(m) = poll().map_err(|e| peer.fail("receiving", e))? {
            return Ok(m);
        }
        polls = polls.wrapping_add(1);
        if polls.is_multiple_of(4096) {
            let e = t0.elapsed();
            if e > LIVENESS_AFTER {
                peer.check_alive()?;
            }
            if e > REPLY {
                bail!("no reply within {REPLY:?} (peer alive but silent: hung?)");
            }
        }
        std::hint::spin_loop();
    }
}

/// Retry `connected` (which waits briefly itself) until it holds, the peer
/// dies, or [`CONNECT`] passes.
fn wait_connected(peer: &Peer, mut connected: impl FnMut() -> bool) -> Result<()> {
    let start = Instant::now();
    while !connected() {
        peer.check_alive()?;
        if start.elapsed() > CONNECT {
            bail!("the peer did not connect within {CONNECT:?}");
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(())
}

/// Records the round trips past the warm-up, which lasts at least
/// `warmup` round trips and at least [`WARMUP_MIN`]: a count alone would
/// give shared memory (2000 round trips in ~3 ms) far less time for the
/// caches, the CPU clocks and the hypervisor to settle than a socket.
struct Recorder {
    h: NsHistogram,
    warmup: u64,
    round_trips: u64,
    start: Instant,
    warm: bool,
    divide: u64,
}

impl Recorder {
    fn new(seg: &Seg) -> Self {
        Recorder {
            h: NsHistogram::new(),
            warmup: seg.warmup,
            round_trips: seg.round_trips,
            start: Instant::now(),
            warm: false,
            divide: if seg.whole_round_trips { 1 } else { 2 },
        }
    }

    /// Whether another round trip is wanted.
    #[inline]
    fn wants(&self) -> bool {
        !self.warm || self.h.len() < self.round_trips
    }

    #[inline]
    fn add(&mut self, i: u64, rtt: Duration) {
        if self.warm {
            self.h.record(rtt.as_nanos() as u64 / self.divide);
        } else if i + 1 >= self.warmup && self.start.elapsed() >= WARMUP_MIN {
            self.warm = true;
        }
    }
}

/// The plant state as the bytes a socket or pipe carries: its `#[repr(C)]`
/// layout, field by field (the cost a non-shared-memory transport pays).
fn encode(s: &PlantState, b: &mut [u8; RAW_BYTES]) {
    b[0..4].copy_from_slice(&s.layout_version.to_ne_bytes());
    b[4..8].copy_from_slice(&s.flags.to_ne_bytes());
    let head = [
        s.seq,
        s.step,
        s.t.to_bits(),
        s.sigma.to_bits(),
        s.u_applied.to_bits(),
        s.u_k,
        s.mono_ns,
        s.t0_ns,
        s.u_effect_step,
        s.sigma_min.to_bits(),
        s.sigma_max.to_bits(),
        s.first_exit[0],
        s.first_exit[1],
        s.first_exit[2],
    ];
    for (c, w) in b[8..120].chunks_exact_mut(8).zip(head) {
        c.copy_from_slice(&w.to_ne_bytes());
    }
    b[120..124].copy_from_slice(&s.dim.to_ne_bytes());
    b[124..128].copy_from_slice(&s.reserved.to_ne_bytes());
    for (c, x) in b[128..].chunks_exact_mut(8).zip(s.x) {
        c.copy_from_slice(&x.to_bits().to_ne_bytes());
    }
}

/// `seq` of an encoded plant state.
fn seq_of(b: &[u8]) -> u64 {
    let mut s = [0; 8];
    s.copy_from_slice(&b[8..16]);
    u64::from_ne_bytes(s)
}

/// Ping-pong over a byte stream (Unix socket, pipes): write the state,
/// read the echo.
fn stream_pings(
    peer: &Peer,
    seg: &Seg,
    w: &mut impl Write,
    r: &mut impl Read,
) -> Result<NsHistogram> {
    let mut rec = Recorder::new(seg);
    let mut st = PlantState::new();
    let (mut out, mut back) = ([0u8; RAW_BYTES], [0u8; RAW_BYTES]);
    let mut i = 0;
    while rec.wants() {
        st.seq = i;
        let t0 = Instant::now();
        encode(&st, &mut out);
        w.write_all(&out).map_err(|e| peer.fail_io("writing", e))?;
        r.read_exact(&mut back)
            .map_err(|e| peer.fail_io("reading the echo", e))?;
        let rtt = t0.elapsed();
        ensure!(seq_of(&back) == i, "echo of {} for ping {i}", seq_of(&back));
        rec.add(i, rtt);
        i += 1;
        peer.progress.store(i, Ordering::Relaxed);
    }
    Ok(rec.h)
}

fn seg_iox(seg: &Seg, state: StateLink) -> Result<NsHistogram> {
    let run = RunId::fresh("tgbench-iox");
    let mut link = PlantLink::open_plant_with(&run, state)?;
    let kind = match state {
        StateLink::PublishSubscribe => PeerKind::Iox,
        StateLink::Blackboard => PeerKind::IoxBoard,
    };
    let (peer, _) = Peer::spawn(kind, &["--id".into(), run.as_str().into()], seg, false)?;
    wait_connected(&peer, || {
        link.wait_for_peer(Duration::from_millis(20)).is_ok()
    })?;
    let mut rec = Recorder::new(seg);
    let mut st = PlantState::new();
    let mut i = 0;
    while rec.wants() {
        st.seq = i;
        let t0 = Instant::now();
        link.send(st).map_err(|e| peer.fail("sending", e))?;
        let c = spin(&peer, t0, || link.try_recv())?;
        let rtt = t0.elapsed();
        ensure!(c.k == i, "command k = {} answered state {i}", c.k);
        rec.add(i, rtt);
        i += 1;
    }
    st.flags = STATE_FINAL;
    link.send(st)?;
    // The link outlives the peer: closing it first would make the peer
    // see its partner gone and fail.
    peer.finish()?;
    drop(link);
    Ok(rec.h)
}

fn seg_raw(seg: &Seg) -> Result<NsHistogram> {
    let run = RunId::fresh("tgbench-raw");
    let link = RawLink::open(&run, RawRole::Ping)?;
    let (peer, _) = Peer::spawn(
        PeerKind::Raw,
        &["--id".into(), run.as_str().into()],
        seg,
        false,
    )?;
    wait_connected(&peer, || {
        link.wait_for_peer(Duration::from_millis(20)).is_ok()
    })?;
    let mut rec = Recorder::new(seg);
    let mut i = 0;
    while rec.wants() {
        let t0 = Instant::now();
        link.send(RawPayload::new(i))
            .map_err(|e| peer.fail("sending", e))?;
        let m = spin(&peer, t0, || link.try_recv())?;
        let rtt = t0.elapsed();
        ensure!(m.seq == i, "echo of {} for ping {i}", m.seq);
        rec.add(i, rtt);
        i += 1;
    }
    link.send(RawPayload::new(RAW_FINAL))?;
    peer.finish()?;
    drop(link);
    Ok(rec.h)
}

/// The floor: one cache line of a shared page, ping-ponged.
pub(crate) fn seg_floor(seg: &Seg) -> Result<NsHistogram> {
    let id = RunId::fresh("floor");
    let path = crate::floor::page_path(id.as_str());
    let page = FloorPage::open(&path, FloorRole::Ping)
        .with_context(|| format!("creating {}", path.display()))?;
    let (peer, _) = Peer::spawn(
        PeerKind::Floor,
        &["--path".into(), path.clone().into_os_string()],
        seg,
        false,
    )?;
    let start = Instant::now();
    let ready = page.wait_ready(CONNECT, || peer.exited().is_none());
    if !ready {
        peer.check_alive()?;
        bail!("the peer did not map the page within {:?}", start.elapsed());
    }
    let mut rec = Recorder::new(seg);
    let mut i = 0;
    while rec.wants() {
        let t0 = Instant::now();
        page.ping(i);
        spin(&peer, t0, || Ok(page.ponged(i).then_some(())))?;
        let rtt = t0.elapsed();
        rec.add(i, rtt);
        i += 1;
    }
    page.finish();
    peer.finish()?;
    Ok(rec.h)
}

fn seg_board<V: BoardPayload>(kind: PeerKind, seg: &Seg) -> Result<NsHistogram> {
    let run = RunId::fresh("tgbench-bb");
    let mut link = RawBoard::<V>::open(&run, RawRole::Ping, kind.pad())?;
    link.warm = kind.warm();
    let (peer, _) = Peer::spawn(kind, &["--id".into(), run.as_str().into()], seg, false)?;
    wait_connected(&peer, || {
        link.wait_for_peer(Duration::from_millis(20)).is_ok()
    })?;
    let mut rec = Recorder::new(seg);
    let mut i = 0;
    while rec.wants() {
        let t0 = Instant::now();
        link.send(V::with_seq(i));
        let m = spin(&peer, t0, || Ok(link.try_recv()))?;
        let rtt = t0.elapsed();
        ensure!(m.seq() == i, "echo of {} for ping {i}", m.seq());
        rec.add(i, rtt);
        i += 1;
    }
    link.send(V::with_seq(RAW_FINAL));
    peer.finish()?;
    drop(link);
    Ok(rec.h)
}

fn seg_reqres(seg: &Seg) -> Result<NsHistogram> {
    let run = RunId::fresh("tgbench-rr");
    let client = RrClient::open(&run)?;
    let (peer, _) = Peer::spawn(
        PeerKind::Reqres,
        &["--id".into(), run.as_str().into()],
        seg,
        false,
    )?;
    wait_connected(&peer, || client.connected())?;
    let mut rec = Recorder::new(seg);
    let mut i = 0;
    while rec.wants() {
        let t0 = Instant::now();
        let pending = client
            .request(RawPayload::new(i))
            .map_err(|e| peer.fail("sending", e))?;
        let m = spin(&peer, t0, || {
            pending
                .receive()
                .map(|r| r.map(|r| *r))
                .map_err(|_| ChannelError::Receive("raw request-response"))
        })?;
        let rtt = t0.elapsed();
        drop(pending);
        ensure!(m.seq == i, "echo of {} for request {i}", m.seq);
        rec.add(i, rtt);
        i += 1;
    }
    drop(client.request(RawPayload::new(RAW_FINAL))?);
    peer.finish()?;
    drop(client);
    Ok(rec.h)
}

/// A private temporary folder, removed when dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new() -> Result<TempDir> {
        let d =
            std::env::temp_dir().join(format!("tauguard-bench-{}", RunId::fresh("uds").as_str()));
        std::fs::create_dir_all(&d).with_context(|| format!("creating {}", d.display()))?;
        Ok(TempDir(d))
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn seg_uds(seg: &Seg) -> Result<NsHistogram> {
    let tmp = TempDir::new()?;
    let path = tmp.0.join("ping.sock");
    let listener =
        UnixListener::bind(&path).with_context(|| format!("binding {}", path.display()))?;
    listener.set_nonblocking(true)?;
    let (peer, _) = Peer::spawn(
        PeerKind::Uds,
        &["--path".into(), path.clone().into_os_string()],
        seg,
        false,
    )?;
    let mut stream = None;
    wait_connected(&peer, || match listener.accept() {
        Ok((s, _)) => {
            stream = Some(s);
            true
        }
        Err(_) => false,
    })?;
    let mut s = stream.context("accepted stream")?;
    s.set_nonblocking(false)?;
    s.set_read_timeout(Some(REPLY))?;
    s.set_write_timeout(Some(REPLY))?;
    let mut r = s.try_clone()?;
    let h = stream_pings(&peer, seg, &mut s, &mut r)?;
    // End of stream is the peer's signal to exit.
    drop((s, r));
    peer.finish()?;
    Ok(h)
}

fn seg_udp(seg: &Seg) -> Result<NsHistogram> {
    let sock = UdpSocket::bind("127.0.0.1:0").context("binding a UDP socket")?;
    let addr = sock.local_addr()?;
    let (peer, _) = Peer::spawn(
        PeerKind::Udp,
        &["--addr".into(), addr.to_string().into()],
        seg,
        false,
    )?;
    // The peer's first datagram tells this side its address.
    sock.set_read_timeout(Some(Duration::from_millis(20)))?;
    let mut hello = [0u8; 16];
    let mut from = None;
    wait_connected(&peer, || match sock.recv_from(&mut hello) {
        Ok((_, a)) => {
            from = Some(a);
            true
        }
        Err(_) => false,
    })?;
    sock.connect(from.context("peer address")?)?;
    // A datagram is whole or absent, so a short timeout can be retried:
    // a dead peer is seen within it instead of after REPLY.
    sock.set_read_timeout(Some(LIVENESS_AFTER))?;
    let mut rec = Recorder::new(seg);
    let mut st = PlantState::new();
    let (mut out, mut back) = ([0u8; RAW_BYTES], [0u8; RAW_BYTES + 1]);
    let mut i = 0;
    while rec.wants() {
        st.seq = i;
        let t0 = Instant::now();
        encode(&st, &mut out);
        sock.send(&out).map_err(|e| peer.fail_io("sending", e))?;
        let n = loop {
            match sock.recv(&mut back) {
                Ok(n) => break n,
                Err(e) if is_timeout(&e) && t0.elapsed() < REPLY => peer.check_alive()?,
                Err(e) => return Err(peer.fail_io("receiving the echo", e)),
            }
        };
        let rtt = t0.elapsed();
        ensure!(
            n == RAW_BYTES && seq_of(&back) == i,
            "echo of {n} bytes, seq {} for ping {i}",
            seq_of(&back)
        );
        rec.add(i, rtt);
        i += 1;
    }
    // An empty datagram is the peer's signal to exit.
    sock.send(&[])?;
    peer.finish()?;
    Ok(rec.h)
}

fn is_timeout(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
    )
}

fn seg_pipe(seg: &Seg) -> Result<NsHistogram> {
    let (peer, pipes) = Peer::spawn(PeerKind::Pipe, &[], seg, true)?;
    let (mut w, mut r) = pipes.context("peer pipes")?;
    let h = stream_pings(&peer, seg, &mut w, &mut r)?;
    // End of file on its stdin is the peer's signal to exit.
    drop((w, r));
    peer.finish()?;
    Ok(h)
}

fn segment(kind: PeerKind, seg: &Seg) -> Result<NsHistogram> {
    match kind {
        PeerKind::Floor => seg_floor(seg),
        PeerKind::Iox => seg_iox(seg, StateLink::PublishSubscribe),
        PeerKind::IoxBoard => seg_iox(seg, StateLink::Blackboard),
        PeerKind::Raw => seg_raw(seg),
        PeerKind::Board => seg_board::<RawPayload>(kind, seg),
        PeerKind::BoardLine => seg_board::<RawPayload>(kind, seg),
        PeerKind::BoardApart | PeerKind::BoardWarm => seg_board::<RawPayload>(kind, seg),
        PeerKind::Board16 => seg_board::<RawPayload16>(kind, seg),
        PeerKind::Board40 => seg_board::<RawWords<4>>(kind, seg),
        PeerKind::Reqres => seg_reqres(seg),
        PeerKind::Uds => seg_uds(seg),
        PeerKind::Udp => seg_udp(seg),
        PeerKind::Pipe => seg_pipe(seg),
    }
}

/// Run the bench.
pub fn run(a: BenchTransportArgs) -> Result<()> {
    ensure!(a.round_trips >= 1, "--round-trips must be at least 1");
    ensure!(a.rounds >= 1, "--rounds must be at least 1");
    quiet_logs();
    cleanup_dead_nodes();
    let cores = available_cores();
    let pin = pin_to_core(a.core_ping);
    if let Some(r) = &pin.reason {
        eprintln!("warning: ping side not pinned: {r}");
    }
    if !cores.contains(&a.core_pong) {
        eprintln!(
            "warning: pong side will not be pinned: core {} not available ({cores:?})",
            a.core_pong
        );
    }
    let dir = super::out_dir("transport", a.out)?;
    let warmup = (a.round_trips / 10).clamp(100, 2000);
    let seg = Seg {
        warmup,
        round_trips: a.round_trips,
        core_pong: a.core_pong,
        // 1 ms a round trip is a hundred times what the slowest takes.
        budget: CONNECT + WARMUP_MIN + Duration::from_millis(warmup + a.round_trips) + EXIT,
        whole_round_trips: false,
    };
    let start = SystemTime::now();
    let t_start = Instant::now();
    let kinds: Vec<PeerKind> = match &a.only {
        None => KINDS.to_vec(),
        Some(list) => list.clone(),
    };
    let mut hists: Vec<NsHistogram> = kinds.iter().map(|_| NsHistogram::new()).collect();
    // Each segment's own percentiles show how much of a tail one VM stall made.
    let mut segments = Vec::new();
    for round in 0..a.rounds as usize {
        // Rotating the order keeps any "first after a spawn" effect off
        // one transport.
        for j in 0..kinds.len() {
            let i = (round + j) % kinds.len();
            let h = segment(kinds[i], &seg).with_context(|| {
                format!("{} (round {} of {})", kinds[i].label(), round + 1, a.rounds)
            })?;
            segments.push(json!({
                "round": round + 1,
                "transport": kinds[i].tag(),
                "one_way_ns": h.percentiles(),
            }));
            hists[i].add(&h);
        }
    }
    let elapsed = t_start.elapsed();

    let p: Vec<_> = hists.iter().map(|h| h.percentiles()).collect();
    let at = |k: PeerKind| kinds.iter().position(|&x| x == k).map(|i| p[i]);
    let floor = at(PeerKind::Floor);
    let ratio = |x: u64, base: u64| x as f64 / base.max(1) as f64;
    let vs_floor = |x: u64, q: fn(&Percentiles) -> u64| floor.map(|f| ratio(x, q(&f)));
    println!(
        "transport bench: one-way latency (round trip / 2) of the {RAW_BYTES}-byte plant state, ns"
    );
    println!(
        "{} interleaved rounds x {} round trips per transport (after >= {warmup} and >= {:?} \
         of warm-up each); \
         ping core {}{}, pong core {}",
        a.rounds,
        a.round_trips,
        WARMUP_MIN,
        a.core_ping,
        if pin.took_effect { "" } else { " (not pinned)" },
        a.core_pong
    );
    println!(
        "{:<21} {:>9} {:>9} {:>9} {:>9} {:>10} {:>10} {:>10}",
        "transport", "p50", "p99", "p99.9", "p99.99", "max", "p50/floor", "p99/floor"
    );
    let shown = |r: Option<f64>| r.map_or("-".to_string(), |r| format!("{r:.2}x"));
    let mut rows = Vec::new();
    for (k, q) in kinds.iter().zip(&p) {
        let (r50, r99) = (vs_floor(q.p50, |f| f.p50), vs_floor(q.p99, |f| f.p99));
        println!(
            "{:<21} {:>9} {:>9} {:>9} {:>9} {:>10} {:>10} {:>10}",
            k.label(),
            q.p50,
            q.p99,
            q.p999,
            q.p9999,
            q.max,
            shown(r50),
            shown(r99)
        );
        rows.push(json!({
            "transport": k.tag(),
            "label": k.label(),
            "one_way_ns": q,
            "p50_vs_floor": r50,
            "p99_vs_floor": r99,
        }));
    }
    let met = |b: bool| if b { "met" } else { "NOT met" };
    let mut goals = serde_json::Map::new();
    if let (Some(tg), Some(f)) = (at(PeerKind::Iox), floor) {
        let g = ratio(tg.p50, f.p50);
        println!(
            "tauguard state link one-way p50 / floor: {g:.2}x (goal <= 2.5x: {}); \
             the same ping-pong is the lockstep handshake, round trip p50 {} ns vs the floor's {} ns",
            met(g <= 2.5),
            2 * tg.p50,
            2 * f.p50
        );
        goals.insert("tauguard_vs_floor_p50".into(), json!(g));
        goals.insert("tauguard_vs_floor_met".into(), json!(g <= 2.5));
    }
    // The link with the state on a blackboard (the commands still on
    // publish-subscribe: a round trip is one of each, halved).
    if let (Some(tb), Some(f)) = (at(PeerKind::IoxBoard), floor) {
        let g = ratio(tb.p50, f.p50);
        print!(
            "tauguard link, state on a blackboard: one-way p50 / floor: {g:.2}x (goal <= 2.5x: {})",
            met(g <= 2.5)
        );
        goals.insert("tauguard_board_vs_floor_p50".into(), json!(g));
        if let Some(tg) = at(PeerKind::Iox) {
            let b = ratio(tb.p50, tg.p50);
            print!("; / the publish-subscribe link at p50: {b:.2}x");
            goals.insert("tauguard_board_vs_tauguard_p50".into(), json!(b));
        }
        println!();
    }
    if let (Some(tg), Some(ps)) = (at(PeerKind::Iox), at(PeerKind::Raw)) {
        let (g50, g99) = (ratio(tg.p50, ps.p50), ratio(tg.p99, ps.p99));
        let ok = g50 <= 1.1 && g99 <= 1.1;
        println!(
            "tauguard vs the raw publish-subscribe it is built on: p50 {g50:.2}x, p99 {g99:.2}x \
             (goal <= 1.1x: {})",
            met(ok)
        );
        goals.insert("tauguard_vs_raw_pubsub_p50".into(), json!(g50));
        goals.insert("tauguard_vs_raw_pubsub_p99".into(), json!(g99));
        goals.insert("tauguard_vs_raw_pubsub_met".into(), json!(ok));
    }
    // The pattern question of issue 16: would a blackboard move the state
    // faster than publish-subscribe, on this machine, in this run?
    if let (Some(bb), Some(ps)) = (at(PeerKind::Board), at(PeerKind::Raw)) {
        let b = ratio(bb.p50, ps.p50);
        println!("raw blackboard / raw publish-subscribe at p50: {b:.2}x");
        goals.insert("blackboard_vs_pubsub_p50".into(), json!(b));
    }
    if let (Some(tg), Some(uds)) = (at(PeerKind::Iox), at(PeerKind::Uds)) {
        let uds_x = ratio(uds.p50, tg.p50);
        println!(
            "Unix socket / tauguard at p50: {uds_x:.1}x (goal >= 5x: {})",
            met(uds_x >= 5.0)
        );
        goals.insert("unix_socket_vs_tauguard_p50".into(), json!(uds_x));
        goals.insert("unix_socket_vs_tauguard_met".into(), json!(uds_x >= 5.0));
    }

    let table = json!({
        "payload_bytes": RAW_BYTES,
        "rounds": a.rounds,
        "round_trips_per_round": a.round_trips,
        "warmup_round_trips_at_least": warmup,
        "warmup_seconds_at_least": WARMUP_MIN.as_secs_f64(),
        "core_ping": a.core_ping,
        "core_pong": a.core_pong,
        "ping_pinned": pin.took_effect,
        "seconds": elapsed.as_secs_f64(),
        "transports": rows,
        "segments": segments,
        "goals": goals,
    });
    super::write_table(&dir, "transport", &table)?;
    let series: Vec<(&str, &NsHistogram)> =
        kinds.iter().map(|k| k.tag()).zip(hists.iter()).collect();
    write_interval_log(&dir.join("transport.hlog"), start, elapsed, &series)?;
    let labelled: Vec<(&str, &NsHistogram)> =
        kinds.iter().map(|k| k.label()).zip(hists.iter()).collect();
    tauguard_plot::percentiles(
        &dir.join("transport-percentiles.svg"),
        "one-way latency of the plant state (round trip / 2)",
        &labelled,
    )?;
    println!("bench folder  {}", dir.display());
    Ok(())
}

/// The peer's end of a byte stream: stdin/stdout as unbuffered files (the
/// std handles buffer, and stdout's line buffering would split an echo).
fn std_files() -> Result<(File, File)> {
    let i = std::io::stdin().as_fd().try_clone_to_owned()?;
    let o = std::io::stdout().as_fd().try_clone_to_owned()?;
    Ok((File::from(i), File::from(o)))
}

/// Echo fixed-size messages until end of stream.
fn echo_stream(r: &mut impl Read, w: &mut impl Write) -> Result<()> {
    let mut b = [0u8; RAW_BYTES];
    loop {
        match r.read_exact(&mut b) {
            Ok(()) => w.write_all(&b).context("echoing")?,
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(()),
            Err(e) => return Err(e).context("reading the next ping"),
        }
    }
}

fn need<'a, T>(v: &'a Option<T>, flag: &str, kind: PeerKind) -> Result<&'a T> {
    v.as_ref()
        .ok_or_else(|| anyhow!("--kind {} needs {flag}", kind.arg()))
}

fn board_peer<V: BoardPayload>(a: &TransportPeerArgs) -> Result<()> {
    let run = RunId::new(need(&a.id, "--id", a.kind)?)?;
    let mut link = RawBoard::<V>::open(&run, RawRole::Pong, a.kind.pad())?;
    link.warm = a.kind.warm();
    link.wait_for_peer(CONNECT)?;
    link.echo_until_final(PEER_IDLE, RAW_FINAL)?;
    Ok(())
}

/// Run as the echoing side of one transport until the timing side ends it.
pub fn peer(a: TransportPeerArgs) -> Result<u8> {
    let max = Duration::from_secs(a.max_seconds);
    std::thread::spawn(move || {
        std::thread::sleep(max);
        eprintln!("tauguard bench transport-peer: still running after {max:?}: exiting");
        tauguard::exit::exit_now(tauguard::exit::PEER_TIMEOUT);
    });
    quiet_logs();
    let pin = pin_to_core(a.core);
    if let Some(r) = pin.reason {
        eprintln!("tauguard bench transport-peer: warning: not pinned: {r}");
    }
    match a.kind {
        PeerKind::Iox | PeerKind::IoxBoard => {
            let run = RunId::new(need(&a.id, "--id", a.kind)?)?;
            let state = if a.kind == PeerKind::IoxBoard {
                StateLink::Blackboard
            } else {
                StateLink::PublishSubscribe
            };
            let mut link = ControllerLink::open_controller_with(&run, state)?;
            link.wait_for_peer(CONNECT)?;
            loop {
                let s = link.recv_until(PEER_IDLE, |_| true)?;
                if s.flags & STATE_FINAL != 0 {
                    break;
                }
                let mut c = ControlCommand::new();
                c.k = s.seq;
                c.state_seq = s.seq;
                c.state_step = s.step;
                c.sigma_sampled = s.sigma;
                link.send(c)?;
            }
        }
        PeerKind::Raw => {
            let run = RunId::new(need(&a.id, "--id", a.kind)?)?;
            let link = RawLink::open(&run, RawRole::Pong)?;
            link.wait_for_peer(CONNECT)?;
            link.echo_until_final(PEER_IDLE)?;
        }
        PeerKind::Floor => {
            let path = need(&a.path, "--path", a.kind)?;
            let page = FloorPage::open(path, FloorRole::Pong)
                .with_context(|| format!("mapping {}", path.display()))?;
            page.echo_until_final(PEER_IDLE)?;
        }
        PeerKind::Board | PeerKind::BoardLine | PeerKind::BoardApart | PeerKind::BoardWarm => {
            board_peer::<RawPayload>(&a)?
        }
        PeerKind::Board16 => board_peer::<RawPayload16>(&a)?,
        PeerKind::Board40 => board_peer::<RawWords<4>>(&a)?,
        PeerKind::Reqres => {
            let run = RunId::new(need(&a.id, "--id", a.kind)?)?;
            let server = RrServer::open(&run)?;
            server.echo_until_final(PEER_IDLE, RAW_FINAL)?;
        }
        PeerKind::Uds => {
            let path = need(&a.path, "--path", a.kind)?;
            let mut s = UnixStream::connect(path)
                .with_context(|| format!("connecting to {}", path.display()))?;
            s.set_read_timeout(Some(PEER_IDLE))?;
            s.set_write_timeout(Some(PEER_IDLE))?;
            let mut w = s.try_clone()?;
            echo_stream(&mut s, &mut w)?;
        }
        PeerKind::Udp => {
            let addr = *need(&a.addr, "--addr", a.kind)?;
            let s = UdpSocket::bind("127.0.0.1:0")?;
            s.connect(addr)?;
            s.set_read_timeout(Some(PEER_IDLE))?;
            s.send(b"hello")?;
            let mut b = [0u8; RAW_BYTES + 1];
            loop {
                let n = s.recv(&mut b).context("waiting for the next ping")?;
                if n == 0 {
                    break;
                }
                s.send(&b[..n])?;
            }
        }
        PeerKind::Pipe => {
            let (mut r, mut w) = std_files()?;
            echo_stream(&mut r, &mut w)?;
        }
    }
    Ok(tauguard::exit::OK)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encode_puts_seq_where_repr_c_does() {
        let mut s = PlantState::new();
        s.seq = 0x0102_0304_0506_0708;
        let mut b = [0u8; RAW_BYTES];
        encode(&s, &mut b);
        assert_eq!(seq_of(&b), s.seq);
        assert_eq!(&b[..4], &s.layout_version.to_ne_bytes());
        assert_eq!(&b[64..72], &s.t0_ns.to_ne_bytes());
        assert_eq!(&b[120..124], &s.dim.to_ne_bytes());
    }
}
